"""How fast is an env step: env steps/s of the MJX tasks per batch size, against raw MJX.

    python -m bench env_step                       # all tasks, batches 1..4096, 50 steps
    python -m bench env_step --tasks ReachWithObstacleV0 --batch-sizes 1,256 --steps 20
    python -m bench env_step --jobs 16             # a many-core GPU host: compile in 16 threads

Per task: compile times of the vmapped ``step``, ``reset`` and ``reset_to`` (measured alone), and
per batch size the env steps/s of one jitted ``lax.scan`` of ``--steps`` vmapped steps from valid
uniform starts, with ``oracle`` actions (the hand moves and makes contacts as in roll-outs),
``random`` ones, or ``raw`` ``mujoco.mjx.step`` with no env logic; never a zero action at rest,
which the MJX solver exits early on. ``--jobs N`` compiles a task's programs in N threads first
(their ``compile_s`` then under that concurrency). No auto-reset inside the scan: keep ``--steps``
below the horizon (120) for representative motion.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
from mujoco import mjx

import envs
from bench import common
from envs import oracle, sampling

MODES = ("oracle", "random", "raw")
REPEATS = 3
COMPILE_BATCH = 16  # batch size at which the step/reset compile times are measured


def make_rollout(env, mode: str, steps: int):
    """jit(vmap(scan of ``steps`` env steps)) for one action mode; args (state0, carry0, keys)."""
    spec = env.spec
    policy = oracle.make_policy(env, 0.2, 1.0)

    if mode == "raw":
        mx = mjx.put_model(env.mj_model)

        def single(data, carry, key):
            def body(d, k):
                a = jax.random.uniform(k, (3,), minval=-1.0, maxval=1.0)
                ctrl = jnp.clip(d.qpos[:3] + spec.action_scale * a, env.ee_low, env.ee_high)
                d = d.replace(ctrl=ctrl)
                d = jax.lax.fori_loop(0, spec.substeps, lambda _, x: mjx.step(mx, x), d)
                return d, None

            data, _ = jax.lax.scan(body, data, jax.random.split(key, steps))
            return data.qpos, carry

        return jax.jit(jax.vmap(single))

    def single(state, carry, key):
        def body(c, k):
            s, pc = c
            if mode == "oracle":
                a, pc = policy(pc, s, k)
            else:
                a = jax.random.uniform(k, (3,), minval=-1.0, maxval=1.0)
            return (env.step(s, a), pc), None

        (state, carry), _ = jax.lax.scan(body, (state, carry), jax.random.split(key, steps))
        return state.pipeline_state.qpos, carry

    return jax.jit(jax.vmap(single))


def raw_init(env, starts):
    """Batched mjx.Data at ``starts`` (at rest), forward-computed, for the raw-MJX mode."""
    mx = mjx.put_model(env.mj_model)

    def one(start):
        d = mjx.make_data(mx)
        d = d.replace(qpos=env.qpos_from_start(start), ctrl=start[env.ee_slice])
        return mjx.forward(mx, d)

    return jax.jit(jax.vmap(one))(starts)


def compile_times(env, key) -> dict:
    """Compile times (s) of jit(vmap(env.step)), jit(vmap(env.reset)), jit(vmap(env.reset_to))."""
    n = COMPILE_BATCH
    keys = jax.random.split(key, n)
    starts, _ = jax.jit(lambda k: sampling.valid_uniform_starts(env, k, n))(key)
    reset = jax.jit(jax.vmap(env.reset))
    reset_to = jax.jit(jax.vmap(env.reset_to))
    step = jax.jit(jax.vmap(env.step))
    r, _ = common.timed(reset, keys, repeats=REPEATS)
    rt, state = common.timed(reset_to, keys, starts, repeats=REPEATS)
    actions = jax.random.uniform(key, (n, env.action_size), minval=-1.0, maxval=1.0)
    s, _ = common.timed(step, state, actions, repeats=REPEATS)
    return {
        "batch": n,
        "step_compile_s": s["compile_s"],
        "reset_compile_s": r["compile_s"],
        "reset_to_compile_s": rt["compile_s"],
        "step_call_s": s["best_s"],
    }


def _aot_compile(fn, args) -> tuple[object, float]:
    t = time.perf_counter()
    compiled = fn.lower(*args).compile()
    return compiled, time.perf_counter() - t


def bench_task(name: str, batch_sizes: list[int], steps: int, seed: int = 0, jobs: int = 1, log=print) -> dict:
    """One task: its compile times, and per batch size the env steps/s of every mode."""
    env = envs.make(name)
    key = jax.random.PRNGKey(seed)
    t = time.perf_counter()
    ct = compile_times(env, key)
    log(f"[{name}] compile: step {ct['step_compile_s']:.1f}s  reset {ct['reset_compile_s']:.1f}s  "
        f"reset_to {ct['reset_to_compile_s']:.1f}s")
    ok, args_for = rollout_inputs(env, key, max(batch_sizes))
    rollouts = {m: make_rollout(env, m, steps) for m in MODES}
    compiled = {}
    if jobs > 1:
        tc = time.perf_counter()
        compiled = compile_ahead(rollouts, args_for, batch_sizes, jobs)
        log(f"[{name}] {len(MODES) * len(batch_sizes)} rollout programs compiled in {time.perf_counter() - tc:.1f}s "
            f"with {jobs} threads")
    per_batch = {}
    for b in batch_sizes:
        row = {"valid_starts": int(ok[:b].sum()), **time_batch(rollouts, compiled, args_for, b, steps)}
        per_batch[str(b)] = row
        log(f"[{name}] batch {b:>6}: oracle {row['oracle']['steps_per_s']:>12,.0f}  random "
            f"{row['random']['steps_per_s']:>12,.0f}  raw {row['raw']['steps_per_s']:>12,.0f} steps/s  "
            f"(compile {row['oracle']['compile_s']:.1f}/{row['random']['compile_s']:.1f}/"
            f"{row['raw']['compile_s']:.1f}s)")
    compiled.clear()
    return {
        "spec": {"timestep": env.spec.timestep, "substeps": env.spec.substeps, "nq": env.mj_model.nq,
                 "nv": env.mj_model.nv, "ngeom": env.mj_model.ngeom,
                 "solver_iterations": int(env.mj_model.opt.iterations),
                 "ls_iterations": int(env.mj_model.opt.ls_iterations)},
        "compile": ct,
        "rollout_compile_method": f"aot_threads_{jobs}" if jobs > 1 else "first_call_minus_best",
        "batches": per_batch,
        "task_wall_s": time.perf_counter() - t,
    }


def rollout_inputs(env, key, bmax: int):
    """Which of ``bmax`` valid uniform starts are valid, and ``args_for(mode, b)``: a roll-out's
    (state0, carry0, keys) for batch size ``b``. Every batch size's inputs are slices of one batch
    of the largest size (one compile each of sampling, reset_to and raw_init instead of one per
    batch size)."""
    k_start, k_run, k_noise = jax.random.split(jax.random.fold_in(key, 1), 3)
    starts, ok = jax.jit(lambda k: sampling.valid_uniform_starts(env, k, bmax))(k_start)
    run_keys = jax.random.split(k_run, bmax)
    noise0 = 0.2 * jax.random.normal(k_noise, (bmax, 3))
    init_all = {"env": jax.jit(jax.vmap(env.reset_to))(run_keys, starts), "raw": raw_init(env, starts)}
    take = jax.jit(lambda tree, b: jax.tree.map(lambda x: x[:b], tree), static_argnums=1)

    def args_for(mode, b):
        return take((init_all["raw" if mode == "raw" else "env"], noise0, run_keys), b)

    return ok, args_for


def compile_ahead(rollouts: dict, args_for, batch_sizes: list[int], jobs: int) -> dict:
    """(mode, batch) -> (compiled, lower+compile s) of every roll-out program, compiled in ``jobs``
    threads at once (XLA compiles release the GIL)."""
    from concurrent.futures import ThreadPoolExecutor

    todo = [(m, b) for b in batch_sizes for m in MODES]
    with ThreadPoolExecutor(jobs) as ex:
        futs = {mb: ex.submit(_aot_compile, rollouts[mb[0]], args_for(*mb)) for mb in todo}
        return {mb: f.result() for mb, f in futs.items()}


def time_batch(rollouts: dict, compiled: dict, args_for, b: int, steps: int) -> dict:
    """Batch size ``b``: env steps/s, best call and compile time per mode, the env's speed over raw
    MJX, and how far raw MJX ends from the random-action env roll-out."""
    row, final_qpos = {}, {}
    for m in MODES:
        args = args_for(m, b)
        if (m, b) in compiled:
            fn, compile_s = compiled[(m, b)]
            timing, out = common.timed(fn, *args, repeats=REPEATS)
        else:
            timing, out = common.timed(rollouts[m], *args, repeats=REPEATS)
            compile_s = timing["compile_s"]
        best = timing["best_s"]
        row[m] = {"steps_per_s": b * steps / best, "best_s": best, "compile_s": compile_s}
        final_qpos[m] = out[0]
        del args, out
    row["env_over_raw_random"] = row["random"]["steps_per_s"] / row["raw"]["steps_per_s"]
    row["env_over_raw_oracle"] = row["oracle"]["steps_per_s"] / row["raw"]["steps_per_s"]
    # Same keys, same ctrl rule: raw MJX must retrace the random-action env rollout exactly.
    row["raw_vs_random_max_qpos_diff"] = float(jnp.max(jnp.abs(final_qpos["raw"] - final_qpos["random"])))
    return row


def print_table(results: dict) -> None:
    print()
    print(f"{'task':<22}{'batch':>7}{'oracle/s':>14}{'random/s':>14}{'raw mjx/s':>14}"
          f"{'env/raw':>9}{'compile s':>11}")
    for name, r in results["tasks"].items():
        for b, row in r["batches"].items():
            print(f"{name:<22}{b:>7}{row['oracle']['steps_per_s']:>14,.0f}{row['random']['steps_per_s']:>14,.0f}"
                  f"{row['raw']['steps_per_s']:>14,.0f}{row['env_over_raw_random']:>9.2f}"
                  f"{row['oracle']['compile_s']:>11.1f}")
    print()
    for name, r in results["tasks"].items():
        c = r["compile"]
        print(f"{name:<22} compile: jit(vmap(step)) {c['step_compile_s']:.1f}s, reset {c['reset_compile_s']:.1f}s,"
              f" reset_to {c['reset_to_compile_s']:.1f}s")


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    p.add_argument("--tasks", default="all", help="'all' (the MJX tasks) or comma-separated task names")
    p.add_argument("--batch-sizes", default="1,16,64,256,1024,4096")
    p.add_argument("--steps", type=int, default=50, help="env steps per scanned roll-out")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=1,
                   help="compile the roll-out programs of a task in this many threads first (AOT); "
                        "their compile_s is then the concurrent lower+compile time")
    a = p.parse_args(argv)
    if a.quick:
        a.tasks, a.batch_sizes, a.steps = "ReachWithObstacleV0", "1,4", 5
    tasks = envs.mjx_names() if a.tasks == "all" else [t.strip() for t in a.tasks.split(",") if t.strip()]
    for t in tasks:
        envs.spec(t)  # clear error for a bad name
    batches = [int(b) for b in a.batch_sizes.split(",")]
    rec = common.Record(__name__, argv, {"tasks": tasks, "batch_sizes": batches, "steps": a.steps, "repeats": REPEATS,
                                         "oracle": {"noise": 0.2, "speed": 1.0}, "jobs": a.jobs}, a.out)
    results = {"tasks": {}}
    for t in tasks:
        results["tasks"][t] = bench_task(t, batches, a.steps, a.seed, a.jobs, log=lambda s: print(s, flush=True))
        rec.save(results)
    print_table(results)
    print(f"wrote {rec.path}")
    return rec.data
