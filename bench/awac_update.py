"""How fast is an AWAC update on the Trainer's path: updates/s of its update loop against a matmul floor.

    python -m bench awac_update                    # batch 1024, UTD 20, 16 vmapped runs, best of 3
    python -m bench awac_update --batch 256,1024,4096 --runs 4

On the ``Trainer`` of ``SETTING`` (clfd's AWAC on ReachWithObstacleV0), per ``--batch`` and learner
(``--learners``: ``policy2x256``, ``paper``): the FLOPs of one update (XLA's ``cost_analysis``
where the backend reports it, and an analytic count of the Dense matmuls), the floor updates/s
they give at the GFLOP/s of a chain of 200 dependent 1024x256 @ 256x256 float32 matmuls, and the
measured updates/s of ``Steps.update_loop`` (``--utd`` updates on batches sampled from D and R,
trip count traced as in a run: ``utdN``) and of that loop vmapped over ``--runs`` learners with
their own hparams, as a sweep (``vmapN``). Data is random (D ``DEMO_ROWS``, R ``ROLLOUT_ROWS``
rows). On a GPU the matmuls run at JAX's default precision (TF32 on recent NVIDIA cards).
"""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from bench import common
from clfd_jax.agents import buffers
from clfd_jax.agents.awac import AWACConfig
from clfd_jax.config import load_config, paper_setting
from clfd_jax.core.trainer import Trainer
from clfd_jax.running import cli

SETTING = tuple(paper_setting("reach_v0", "clfd"))  # the paper's clfd on ReachWithObstacleV0
CONFIGS = {"policy2x256": ("learner.policy_hidden=[256, 256]",), "paper": ()}  # the learners' overrides
QUICK = ("learner.buffer_capacity=2000",)
MATMUL_M, MATMUL_K, MATMUL_ITERS = 1024, 256, 200
DEMO_ROWS, ROLLOUT_ROWS = 1_200, 100_000  # D: 10 demos of 120 steps; R: half of a 200k-step run's roll-outs
DONE_FRACTION = 0.05


def matmul_floor(repeats: int) -> dict:
    """GFLOP/s of ``MATMUL_ITERS`` chained [M, K] @ [K, K] float32 matmuls in one program."""
    kx, kw = jax.random.split(jax.random.PRNGKey(0))
    x = jax.random.normal(kx, (MATMUL_M, MATMUL_K), jnp.float32)
    w = jnp.linalg.qr(jax.random.normal(kw, (MATMUL_K, MATMUL_K), jnp.float32))[0]
    chain = jax.jit(lambda x, w: jax.lax.fori_loop(0, MATMUL_ITERS, lambda _, y: y @ w, x))
    t, _ = common.timed(chain, x, w, repeats=repeats)
    gflop = 2 * MATMUL_M * MATMUL_K * MATMUL_K * MATMUL_ITERS / 1e9
    return {"shape": [MATMUL_M, MATMUL_K, MATMUL_K], "iters": MATMUL_ITERS, "gflop_per_call": gflop,
            **t, "gflops": gflop / t["best_s"]}


def _dense_flops(sizes: list[int], batch: int) -> tuple[int, int]:
    """(forward, backward) matmul FLOPs of an MLP ``sizes[0] -> ... -> sizes[-1]`` on ``batch`` rows;
    backward = weight gradients of every layer + input gradients of all but the first (data) layer."""
    layers = list(zip(sizes[:-1], sizes[1:]))
    fwd = sum(2 * batch * i * o for i, o in layers)
    return fwd, fwd + sum(2 * batch * i * o for i, o in layers[1:])


def analytic_update_flops(cfg: AWACConfig, batch: int, obs_size: int, action_size: int) -> int:
    """Dense-layer matmul FLOPs of one ``update`` (LayerNorm, activations and Adam left out)."""
    p_fwd, p_bwd = _dense_flops([obs_size, *cfg.policy_hidden, action_size], batch)
    c_fwd, c_bwd = _dense_flops([obs_size + action_size, *cfg.critic_hidden, 1], batch)
    n, k = cfg.num_critics, cfg.value_samples
    critic = p_fwd + n * c_fwd + n * (c_fwd + c_bwd)  # pi(s'), target Q(s', a'), online Q(s, a) + grad
    policy = p_fwd + p_bwd + n * (k + 1) * c_fwd  # pi(s) + grad, Q at the dataset and k sampled actions
    return critic + policy


def xla_flops(compiled) -> float | None:
    """``cost_analysis()["flops"]`` of a compiled program, None where the backend gives none."""
    try:
        cost = compiled.cost_analysis()
    except NotImplementedError:
        return None
    if isinstance(cost, (list, tuple)):  # older jax: one dict per device program
        cost = cost[0] if cost else None
    return float(cost["flops"]) if cost and "flops" in cost else None


@functools.partial(jax.jit, static_argnums=(1, 2, 3))
def random_buffer(key: jax.Array, rows: int, obs_size: int, action_size: int) -> buffers.ReplayBuffer:
    """A replay buffer of ``rows`` random transitions, full."""
    k_obs, k_next, k_act, k_done = jax.random.split(key, 4)
    steps = buffers.Transitions(
        obs=jax.random.normal(k_obs, (rows, obs_size), jnp.float32),
        action=jax.random.uniform(k_act, (rows, action_size), jnp.float32, -1.0, 1.0),
        reward=-jnp.ones((rows,), jnp.float32),
        next_obs=jax.random.normal(k_next, (rows, obs_size), jnp.float32),
        done=(jax.random.uniform(k_done, (rows,)) < DONE_FRACTION).astype(jnp.float32),
    )
    empty = buffers.ReplayBuffer.create(rows, obs_size, action_size)
    return buffers.add_transitions(empty, steps, jnp.ones((rows,), bool))


def sweep_hparams(trainer: Trainer, overrides: list[str], runs: int):
    """``runs`` stacked ``Trainer.hparams_for`` of sweep points (lambda and learning rates differ per run)."""
    lams = np.linspace(0.1, 1.0, runs)
    lrs = np.geomspace(1e-4, 1e-3, runs)
    points = [trainer.hparams_for(load_config(None, [*SETTING, *overrides, f"learner.lam={lam}",
                                                     f"learner.actor_lr={lr}", f"learner.critic_lr={lr}"]))
              for lam, lr in zip(lams.tolist(), lrs.tolist())]
    return jax.tree.map(lambda *xs: jnp.stack(xs), *points)


def _row(updates: int, t: dict, update_gflop: float, floor: float, finite) -> dict:
    ups = updates / t["best_s"]
    return {"updates_per_call": updates, **t, "updates_per_s": ups, "ms_per_update": 1e3 / ups,
            "achieved_gflops": ups * update_gflop, "fraction_of_floor": ups / floor, "finite": bool(jnp.all(finite))}


def bench_config(overrides: list[str], utd: int, runs: int, repeats: int, floor_gflops: float,
                 seed: int = 0, log=print) -> dict:
    """One learner config: its update's FLOPs and floor, and the updates/s of its timed programs."""
    trainer = Trainer(load_config(None, [*SETTING, *overrides]))
    cfg, env = trainer.learner.static, trainer.env
    obs_size, action_size = env.observation_size, env.action_size
    log(f"  policy {cfg.policy_hidden}, critics {cfg.num_critics} x {cfg.critic_hidden}, layer norm "
        f"{cfg.layer_norm}, demo fraction {trainer.cfg.learner.demo_fraction}")
    keys = jax.random.split(jax.random.PRNGKey(seed), 3)  # init, data, update
    fresh = jax.jit(lambda k: trainer.learner.init(k, obs_size, action_size))
    rollout_rows = min(trainer.cfg.learner.buffer_capacity, ROLLOUT_ROWS)

    def data(key):
        k_demo, k_roll = jax.random.split(key)
        return (random_buffer(k_demo, DEMO_ROWS, obs_size, action_size),
                random_buffer(k_roll, rollout_rows, obs_size, action_size))

    demo, rollout = jax.block_until_ready(data(keys[1]))
    state0 = fresh(keys[0])
    cost = update_cost(trainer, state0, demo, rollout, keys, floor_gflops)
    xla_text = f"{cost['update_flops_xla'] / 1e9:.3f}" if cost["update_flops_xla"] else "n/a"
    log(f"  update: XLA {xla_text} GFLOP, analytic {cost['update_flops_analytic'] / 1e9:.3f} GFLOP, "
        f"floor {cost['floor_updates_per_s']:.1f} updates/s")
    rows = {}
    for name, (updates, run, carry) in loop_programs(trainer, overrides, utd, runs, fresh, data,
                                                     state0, demo, rollout, keys).items():
        t, (_, tally) = common.timed(run, carry, repeats=repeats, chain=True)
        rows[name] = _row(updates, t, cost["update_gflop"], cost["floor_updates_per_s"],
                          tally["first_nonfinite_update"] < 0)
        log(f"  {name:<8} {rows[name]['updates_per_s']:8.1f} updates/s  "
            f"({rows[name]['fraction_of_floor']:.2f} of floor, compile {rows[name]['compile_s']:.1f}s)")
    return {
        "policy_hidden": list(cfg.policy_hidden),
        "critic_hidden": list(cfg.critic_hidden),
        "num_critics": cfg.num_critics,
        "critic_layer_norm": cfg.layer_norm,
        "demo_fraction": trainer.cfg.learner.demo_fraction,
        "obs_size": obs_size,
        "action_size": action_size,
        "rollout_rows": rollout_rows,
        **cost,
        "modes": rows,
    }


def update_cost(trainer: Trainer, state0, demo, rollout, keys, floor_gflops: float) -> dict:
    """One ``update``'s FLOPs (XLA's where the backend reports them, else the analytic count), its
    AOT compile time and the floor updates/s they give at ``floor_gflops``."""
    cfg, env, batch = trainer.learner.static, trainer.env, trainer.cfg.learner.batch_size
    _, k_data, k_update = keys
    one, is_demo = buffers.sample_balanced_tagged(demo, rollout, k_data, batch, 0.5)
    t = time.perf_counter()
    compiled = jax.jit(trainer.learner.update).lower(state0, one, is_demo, k_update, trainer.hp.learner).compile()
    aot_compile_s = time.perf_counter() - t
    flops_xla = xla_flops(compiled)
    flops_analytic = analytic_update_flops(cfg, batch, env.observation_size, env.action_size)
    update_gflop = (flops_xla or flops_analytic) / 1e9
    return {
        "update_flops_xla": flops_xla,
        "update_flops_analytic": flops_analytic,
        "update_gflop": update_gflop,
        "update_flop_source": "xla" if flops_xla else "analytic",
        "update_aot_compile_s": aot_compile_s,
        "floor_updates_per_s": floor_gflops / update_gflop,
        "floor_updates_per_s_analytic": floor_gflops / (flops_analytic / 1e9),
    }


def loop_programs(trainer: Trainer, overrides: list[str], utd: int, runs: int, fresh, data, state0, demo, rollout,
                  keys) -> dict:
    """name -> (updates per call, call, carry): ``utdN``, ``Steps.update_loop`` of ``utd`` updates
    (trip count traced as in a run); ``vmapN``, that loop vmapped over ``runs`` learners with their
    own data and hparams, as a sweep."""
    k_init, k_data, k_update = keys

    def loop(learner, demo, rollout, n_updates, key, hp):
        return trainer.steps.update_loop(learner, demo, rollout, n_updates, key, hp, trainer.steps.new_tally())

    single = jax.jit(loop, donate_argnums=0)
    vmapped = jax.jit(jax.vmap(loop), donate_argnums=0)
    v_demo, v_rollout = jax.vmap(data)(jax.random.split(jax.random.fold_in(k_data, 1), runs))
    v_keys = jax.random.split(k_update, runs)
    v_hp = sweep_hparams(trainer, overrides, runs)
    n_updates, v_n_updates = jnp.int32(utd), jnp.full((runs,), utd, jnp.int32)
    return {
        f"utd{utd}": (utd, lambda c: single(c[0], demo, rollout, n_updates, k_update, trainer.hp), (state0, None)),
        f"vmap{runs}": (runs * utd, lambda c: vmapped(c[0], v_demo, v_rollout, v_n_updates, v_keys, v_hp),
                        (jax.jit(jax.vmap(fresh))(jax.random.split(k_init, runs)), None)),
    }


def print_table(results: dict) -> None:
    mm = results["matmul"]
    print(f"\nmatmul floor: {mm['gflops']:.1f} GFLOP/s ({'x'.join(map(str, mm['shape']))} f32, {mm['iters']} chained)")
    print(f"{'batch':>6} {'config':<13}{'mode':<9}{'updates/s':>11}{'ms/update':>11}{'GFLOP/s':>9}{'of floor':>10}"
          f"{'compile s':>11}   update GFLOP xla/analytic, floor/s")
    for batch, configs in results["batches"].items():
        for name, c in configs.items():
            xla = f"{c['update_flops_xla'] / 1e9:.2f}" if c["update_flops_xla"] else "n/a"
            for i, (mode, r) in enumerate(c["modes"].items()):
                extra = (f"   {xla}/{c['update_flops_analytic'] / 1e9:.2f}, {c['floor_updates_per_s']:.1f}"
                         if i == 0 else "")
                print(f"{batch:>6} {name:<13}{mode:<9}{r['updates_per_s']:>11.1f}{r['ms_per_update']:>11.1f}"
                      f"{r['achieved_gflops']:>9.1f}{r['fraction_of_floor']:>10.2f}{r['compile_s']:>11.1f}{extra}")


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    p.add_argument("--batch", default="1024", help="comma-separated batch sizes (learner.batch_size)")
    p.add_argument("--utd", type=int, default=20, help="updates per call")
    p.add_argument("--runs", type=int, default=16, help="independent learners of the vmapped program")
    p.add_argument("--repeats", type=int, default=3, help="timed calls after the first; the best is kept")
    p.add_argument("--learners", default=",".join(CONFIGS), help=f"comma-separated, from {', '.join(CONFIGS)}")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    extra = ()
    if a.quick:
        a.batch, a.runs, a.utd, a.repeats, a.learners, extra = "32", 2, 2, 1, "policy2x256", QUICK
    batches = [int(b) for b in a.batch.split(",")]
    learners = {n: CONFIGS[n] for n in cli.names(a.learners, CONFIGS, "learners")}
    rec = common.Record(__name__, argv, {"setting": list(SETTING), "batch": batches,
                                         "learners": {n: list(o) for n, o in learners.items()},
                                         "overrides": list(extra),
                                         "utd": a.utd, "runs": a.runs, "repeats": a.repeats, "demo_rows": DEMO_ROWS,
                                         "seed": a.seed}, a.out)
    results = {"matmul": matmul_floor(a.repeats), "batches": {}}
    print(f"matmul floor: {results['matmul']['gflops']:.1f} GFLOP/s", flush=True)
    for batch in batches:
        results["batches"][str(batch)] = configs = {}
        for name, overrides in learners.items():
            print(f"[batch {batch}, {name}]", flush=True)
            configs[name] = bench_config([*overrides, f"learner.batch_size={batch}", *extra], a.utd, a.runs, a.repeats,
                                         results["matmul"]["gflops"], a.seed, log=lambda s: print(s, flush=True))
            rec.save(results)
    print_table(results)
    print(f"wrote {rec.path}")
    return rec.data
