"""The vmapped sweep of N runs against the same N runs one after another (same process, config).

    python bench/sweep_vs_sequential.py --runs 16 --out bench/results/sweep_vs_sequential_cpu.json \
        run.total_env_steps=2000

Both sides run the whole-run program (``clfd_jax.whole_run``): the sweep as one
``vmap``-ed call over N seeds (``clfd_jax.sweep.Sweep``, one device), the sequential side as
the unbatched program called N times. Compile time is measured apart from run time. Reported:
``sequential_s / sweep_s`` (the speed-up of batching) and ``sweep_s / single_run_s`` (the
issue's target: at most 3 on one GPU), and whether both sides gave the same evaluation curves.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from bench.machine import machine_info  # noqa: E402
from clfd_jax.grid import Grid  # noqa: E402
from clfd_jax.sweep import Sweep  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="configs/reach_v0/clfd.yaml")
    p.add_argument("--runs", type=int, default=16)
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("overrides", nargs="*")
    args = p.parse_args()

    grid = Grid(name="bench", config=args.config, overrides=tuple(args.overrides),
                axes=(("run.seed", tuple(range(args.runs))),))
    sweep = Sweep(grid, n_devices=1, segment_points=10**9)  # the whole run in one call
    targets = jnp.asarray(sweep.padded_targets)

    t = time.perf_counter()
    plan = sweep.plan()
    state, hp = sweep.batch_inputs(list(range(args.runs)))
    t = time.perf_counter()
    _, rows = sweep.run_segment(state, hp, 0)
    jax.block_until_ready(rows)
    sweep_s = time.perf_counter() - t
    swept = jax.device_get(rows)

    single = jax.jit(sweep.whole.segment)
    s0 = sweep.initial_state(sweep.point_cfgs[0])
    t = time.perf_counter()
    compiled = single.lower(s0, sweep.trainer.hparams_for(sweep.point_cfgs[0]), targets).compile()
    single_compile_s = time.perf_counter() - t
    times, same = [], []
    for i, cfg in enumerate(sweep.point_cfgs):
        s, h = sweep.initial_state(cfg), sweep.trainer.hparams_for(cfg)
        t = time.perf_counter()
        _, r = compiled(s, h, targets)
        jax.block_until_ready(r)
        times.append(time.perf_counter() - t)
        r = jax.device_get(r)
        same.append(bool(np.array_equal(r["env_steps"], swept["env_steps"][i])
                         and np.array_equal(r["success_rate"], swept["success_rate"][i])))
    sequential_s = float(np.sum(times))
    env_steps = int(np.sum(swept["env_steps"][:, -1]))
    result = {
        "machine": machine_info(), "config": args.config, "overrides": args.overrides, "runs": args.runs,
        "sweep_compile_s": plan["compile_s"], "single_compile_s": round(single_compile_s, 1),
        "sweep_s": round(sweep_s, 2), "sequential_s": round(sequential_s, 2),
        "single_run_s": round(float(np.mean(times)), 2),
        "speedup_sequential_over_sweep": round(sequential_s / sweep_s, 2),
        "sweep_over_single_run": round(sweep_s / float(np.mean(times)), 2),
        "sweep_env_steps_per_s": round(env_steps / sweep_s), "runs_with_identical_curves": int(sum(same)),
        "plan": plan,
    }
    print(json.dumps(result, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
