"""How long does a sweep take: N runs vmapped as one program against the same N runs one after another.

    python -m bench sweep_vs_sequential [--task reach_v0 --method clfd] [--runs 16] [section.key=value ...]

Both sides run the whole-run program (``clfd_jax.core.whole_run``) over N seeds: the sweep as one
``vmap``-ed call (``clfd_jax.running.sweep.Sweep``, one device, the whole run in one segment), the
sequential side as the unbatched program called N times. Compile time is measured apart from
run time. Reported: ``sequential_s / sweep_s`` (the speed-up of batching), ``sweep_s /
single_run_s`` (what N runs cost against one), and how many runs gave the same evaluation curves
on both sides (a batched matmul may round differently from an unbatched one).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from bench import common
from clfd_jax.core.grid import Grid
from clfd_jax.running.sweep import Sweep

QUICK = (*common.TINY_LEARNER, "curriculum.max_candidates=2", "run.total_env_steps=200", "run.eval_every=100")


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    common.add_setting(p, "clfd")
    p.add_argument("--runs", type=int, default=16)
    p.add_argument("overrides", nargs="*")
    a = p.parse_args(argv)
    if a.quick:
        a.runs, a.overrides = 2, [*QUICK, *a.overrides]
    a.overrides = common.setting(a)
    rec = common.Record(__name__, argv, {"config": a.config, "overrides": a.overrides, "runs": a.runs}, a.out)
    grid = Grid(name="bench", config=a.config, overrides=tuple(a.overrides), axes=(("run.seed", tuple(range(a.runs))),))
    sweep = Sweep(grid, n_devices=1, segment_points=10**9)  # the whole run in one call
    targets = jnp.asarray(sweep.padded_targets)
    plan = sweep.plan()
    state, hp = sweep.batch_inputs(list(range(a.runs)))
    t_sweep, (_, rows) = common.timed(sweep.run_segment, state, hp, 0, repeats=0)
    swept = jax.device_get(rows)

    single = jax.jit(sweep.whole.segment)
    s0 = sweep.initial_state(sweep.point_cfgs[0])
    t = time.perf_counter()
    compiled = single.lower(s0, sweep.trainer.hparams_for(sweep.point_cfgs[0]), targets).compile()
    single_compile_s = time.perf_counter() - t
    times, same = [], []
    for i, cfg in enumerate(sweep.point_cfgs):
        s, h = jax.block_until_ready((sweep.initial_state(cfg), sweep.trainer.hparams_for(cfg)))
        t_run, (_, r) = common.timed(compiled, s, h, targets, repeats=0)
        times.append(t_run["first_s"])
        r = jax.device_get(r)
        same.append(bool(np.array_equal(r["env_steps"], swept["env_steps"][i])
                         and np.array_equal(r["success_rate"], swept["success_rate"][i])))
    sweep_s, sequential_s, single_s = t_sweep["first_s"], float(np.sum(times)), float(np.mean(times))
    env_steps = int(np.sum(swept["env_steps"][:, -1]))
    results = {
        "sweep_compile_s": plan["compile_s"], "single_compile_s": round(single_compile_s, 1),
        "sweep_s": round(sweep_s, 2), "sequential_s": round(sequential_s, 2), "single_run_s": round(single_s, 2),
        "speedup_sequential_over_sweep": round(sequential_s / sweep_s, 2),
        "sweep_over_single_run": round(sweep_s / single_s, 2),
        "sweep_env_steps_per_s": round(env_steps / sweep_s), "runs_with_identical_curves": int(sum(same)),
        "plan": plan,
    }
    print({k: v for k, v in results.items() if k != "plan"}, flush=True)
    return rec.save(results)
