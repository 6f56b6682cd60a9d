"""How fast is an AWAC update: updates/s of ``clfd_jax.agents.awac`` against a matmul floor.

    python -m bench awac_update                    # batch 1024, UTD 20, 16 vmapped runs, best of 3
    python -m bench awac_update --batch 256,1024,4096 --runs 4

What is measured, in one process, with obs size 10 and action size 3:
  * matmul floor: GFLOP/s of a jitted chain of 200 dependent 1024x256 @ 256x256 float32 matmuls
    (one ``lax.fori_loop``, orthogonal right factor so values stay bounded);
  * FLOPs of one ``update`` at each ``--batch``: XLA's ``compile().cost_analysis()["flops"]``
    where the backend reports it, and an analytic count of the Dense-layer matmuls (forward,
    weight and input gradients); floor updates/s = matmul GFLOP/s / update GFLOP;
  * for two learners (``--learners``), ``policy2x256`` (policy and critics 2x256) and ``paper`` (``AWACConfig()``,
    policy 4x256), updates/s and fraction of the floor of
      - ``utd1``: ``--utd`` host-side calls of ``jit(update)`` (state donated), blocked at the end;
      - ``utdN``: one ``jit(update_many)`` call doing ``--utd`` updates in a ``lax.scan``;
      - ``vmapN``: ``jit(vmap(update_many))`` over ``--runs`` independent learner states, batch
        sets and hyperparameters (a stacked ``AWACHparams``): aggregate updates/s.

Data is random: obs / next_obs ~ N(0, 1), actions ~ U(-1, 1), rewards -1, 5% of done = 1.
Timing: ``bench.common.timed`` (one call with compilation, then the best of ``--repeats``). On a
GPU the float32 matmuls (floor and networks alike) run at JAX's default precision (TF32 on
recent NVIDIA cards).
"""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from bench import common
from clfd_jax.agents.awac import AWACConfig, AWACHparams, Batch, init, update, update_many

OBS_SIZE, ACTION_SIZE = 10, 3
CONFIGS = {"policy2x256": AWACConfig(policy_hidden=(256, 256)), "paper": AWACConfig()}
MATMUL_M, MATMUL_K, MATMUL_ITERS = 1024, 256, 200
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


def analytic_update_flops(cfg: AWACConfig, batch: int) -> int:
    """Dense-layer matmul FLOPs of one ``update`` (LayerNorm, activations and Adam left out)."""
    p_fwd, p_bwd = _dense_flops([OBS_SIZE, *cfg.policy_hidden, ACTION_SIZE], batch)
    c_fwd, c_bwd = _dense_flops([OBS_SIZE + ACTION_SIZE, *cfg.critic_hidden, 1], batch)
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


def random_batches(key: jax.Array, lead: tuple[int, ...]) -> Batch:
    """Random transitions with leading shape ``lead`` (e.g. (U, B) or (runs, U, B))."""
    k_obs, k_next, k_act, k_done = jax.random.split(key, 4)
    return Batch(
        obs=jax.random.normal(k_obs, (*lead, OBS_SIZE), jnp.float32),
        action=jax.random.uniform(k_act, (*lead, ACTION_SIZE), jnp.float32, -1.0, 1.0),
        reward=-jnp.ones(lead, jnp.float32),
        next_obs=jax.random.normal(k_next, (*lead, OBS_SIZE), jnp.float32),
        done=(jax.random.uniform(k_done, lead) < DONE_FRACTION).astype(jnp.float32),
    )


def sweep_hparams(runs: int) -> AWACHparams:
    """``runs`` stacked hyperparameter sets (lambda and learning rates differ per run)."""
    lams = np.linspace(0.1, 1.0, runs)
    lrs = np.geomspace(1e-4, 1e-3, runs)
    sets = [AWACHparams.create(lam=lam, actor_lr=lr, critic_lr=lr) for lam, lr in zip(lams, lrs)]
    return jax.tree.map(lambda *xs: jnp.stack(xs), *sets)


def _row(updates: int, t: dict, update_gflop: float, floor: float, finite) -> dict:
    ups = updates / t["best_s"]
    return {"updates_per_call": updates, **t, "updates_per_s": ups, "ms_per_update": 1e3 / ups,
            "achieved_gflops": ups * update_gflop, "fraction_of_floor": ups / floor, "finite": bool(jnp.all(finite))}


def bench_config(cfg: AWACConfig, batch: int, utd: int, runs: int, repeats: int, floor_gflops: float,
                 seed: int = 0, log=print) -> dict:
    k_init, k_data, k_update = jax.random.split(jax.random.PRNGKey(seed), 3)
    fresh = jax.jit(functools.partial(init, obs_size=OBS_SIZE, action_size=ACTION_SIZE, cfg=cfg))
    hp = AWACHparams.default()
    batches = jax.block_until_ready(random_batches(k_data, (utd, batch)))
    keys = list(jax.random.split(k_update, utd))

    state0, one = fresh(k_init), jax.tree.map(lambda x: x[0], batches)
    t = time.perf_counter()
    compiled = jax.jit(update, static_argnames="cfg").lower(state0, one, keys[0], hp, cfg=cfg).compile()
    aot_compile_s = time.perf_counter() - t
    flops_xla = xla_flops(compiled)
    flops_analytic = analytic_update_flops(cfg, batch)
    update_gflop = (flops_xla or flops_analytic) / 1e9
    floor = floor_gflops / update_gflop
    xla_text = f"{flops_xla / 1e9:.3f}" if flops_xla else "n/a"
    log(f"  update: XLA {xla_text} GFLOP, analytic {flops_analytic / 1e9:.3f} GFLOP, floor {floor:.1f} updates/s")

    step = jax.jit(update, static_argnames="cfg", donate_argnums=0)
    singles = [jax.tree.map(lambda x, i=i: x[i], batches) for i in range(utd)]

    def host_loop(carry):
        state = carry[0]
        for b, k in zip(singles, keys):
            state, metrics = step(state, b, k, hp, cfg=cfg)
        return state, metrics

    many = jax.jit(update_many, static_argnames="cfg", donate_argnums=0)
    vmany = jax.jit(jax.vmap(functools.partial(update_many, cfg=cfg)), donate_argnums=0)
    v_batches = random_batches(jax.random.fold_in(k_data, 1), (runs, utd, batch))
    v_keys = jax.random.split(k_update, runs)
    v_hp = sweep_hparams(runs)
    programs = {
        "utd1": (utd, host_loop, (state0, None)),
        f"utd{utd}": (utd, lambda c: many(c[0], batches, k_update, hp, cfg=cfg), (fresh(k_init), None)),
        f"vmap{runs}": (runs * utd, lambda c: vmany(c[0], v_batches, v_keys, v_hp),
                        (jax.jit(jax.vmap(fresh))(jax.random.split(k_init, runs)), None)),
    }
    rows = {}
    for name, (updates, run, carry) in programs.items():
        t, (_, metrics) = common.timed(run, carry, repeats=repeats, chain=True)
        rows[name] = _row(updates, t, update_gflop, floor, metrics.finite)
        log(f"  {name:<8} {rows[name]['updates_per_s']:8.1f} updates/s  "
            f"({rows[name]['fraction_of_floor']:.2f} of floor, compile {rows[name]['compile_s']:.1f}s)")
    return {
        "policy_hidden": list(cfg.policy_hidden),
        "critic_hidden": list(cfg.critic_hidden),
        "num_critics": cfg.num_critics,
        "update_flops_xla": flops_xla,
        "update_flops_analytic": flops_analytic,
        "update_gflop": update_gflop,
        "update_flop_source": "xla" if flops_xla else "analytic",
        "update_aot_compile_s": aot_compile_s,
        "floor_updates_per_s": floor,
        "floor_updates_per_s_analytic": floor_gflops / (flops_analytic / 1e9),
        "modes": rows,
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
                extra = f"   {xla}/{c['update_flops_analytic'] / 1e9:.2f}, {c['floor_updates_per_s']:.1f}" if i == 0 else ""
                print(f"{batch:>6} {name:<13}{mode:<9}{r['updates_per_s']:>11.1f}{r['ms_per_update']:>11.1f}"
                      f"{r['achieved_gflops']:>9.1f}{r['fraction_of_floor']:>10.2f}{r['compile_s']:>11.1f}{extra}")


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    p.add_argument("--batch", default="1024", help="comma-separated batch sizes")
    p.add_argument("--utd", type=int, default=20, help="updates per call (and host calls of the utd1 loop)")
    p.add_argument("--runs", type=int, default=16, help="independent learners of the vmapped program")
    p.add_argument("--repeats", type=int, default=3, help="timed calls after the first; the best is kept")
    p.add_argument("--learners", default=",".join(CONFIGS), help=f"comma-separated, from {', '.join(CONFIGS)}")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    if a.quick:
        a.batch, a.runs, a.utd, a.repeats, a.learners = "32", 2, 2, 1, "policy2x256"
    batches = [int(b) for b in a.batch.split(",")]
    learners = {n: CONFIGS[n] for n in a.learners.split(",")}
    rec = common.Record(__name__, argv, {"batch": batches, "learners": list(learners), "utd": a.utd, "runs": a.runs,
                                         "repeats": a.repeats, "obs_size": OBS_SIZE, "action_size": ACTION_SIZE,
                                         "seed": a.seed}, a.out)
    results = {"matmul": matmul_floor(a.repeats), "batches": {}}
    print(f"matmul floor: {results['matmul']['gflops']:.1f} GFLOP/s", flush=True)
    for batch in batches:
        results["batches"][str(batch)] = configs = {}
        for name, cfg in learners.items():
            print(f"[batch {batch}, {name}] policy {cfg.policy_hidden}, critics {cfg.num_critics} x {cfg.critic_hidden}",
                  flush=True)
            configs[name] = bench_config(cfg, batch, a.utd, a.runs, a.repeats, results["matmul"]["gflops"], a.seed,
                                         log=lambda s: print(s, flush=True))
            rec.save(results)
    print_table(results)
    print(f"wrote {rec.path}")
    return rec.data
