"""What a sweep costs before its first segment runs: its runs' initial states, then its program.

    python bench/sweep_startup.py --out bench/results/sweep_startup_cpu.json [--task reach_v0] [--method awac]
        [--seeds 10] [--no-compile]

``python -m clfd_jax.reproduce`` builds every (task, method) sweep in a fresh process: the env
and trainer (``Sweep``), one initial state per seed (a demo pool of oracle roll-outs, then
``Trainer.init``), the stacked batch on the device, then the program's lowering and compilation.
Times each of these from process start (imports included), so that the part that grows with the
number of seeds shows: on the GPU machine of session 8 the sweeps spent ~60 s there before
compiling. Run it with ``CLFD_JAX_NO_COMPILE_CACHE=1`` for a fresh process's cost.
"""

from __future__ import annotations

import time

T0 = time.perf_counter()

import argparse  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from bench.machine import machine_info  # noqa: E402
from clfd_jax import compile_cache, reproduce, sweep  # noqa: E402


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="reach_v0", choices=list(reproduce.TASK_ALIASES))
    p.add_argument("--method", default="awac", choices=list(reproduce.METHODS))
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--no-compile", action="store_true", help="stop after lowering the program")
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    compile_cache.enable()
    laps: dict[str, float] = {"imports": time.perf_counter() - T0}

    def lap(name):
        laps[name] = round(time.perf_counter() - T0 - sum(laps.values()), 2)
        print(f"{name}: {laps[name]} s", flush=True)

    grid = reproduce.task_grid(a.task, a.method, list(range(a.seeds)), reproduce.BUDGETS[a.task], [])
    s = sweep.Sweep(grid)
    lap("env_and_trainer")
    for i, cfg in enumerate(s.point_cfgs):
        jax.block_until_ready(s.initial_state(cfg))
        lap(f"initial_state_seed{i}")
    state, hp = s.batch_inputs(s._batch_indices(len(s.points), 0))
    jax.block_until_ready(state)
    lap("stack_and_place")
    lowered = s.program().lower(state, hp, jnp.asarray(s.padded_targets[: s.segment_points]))
    lap("trace_and_lower")
    if not a.no_compile:
        lowered.compile()
        lap("compile")
    seeds = [v for k, v in laps.items() if k.startswith("initial_state_seed")]
    out = {"machine": machine_info(), "task": a.task, "method": a.method, "seeds": a.seeds, "laps_s": laps,
           "initial_states_s": round(sum(seeds), 2), "first_seed_s": seeds[0],
           "later_seeds_mean_s": round(sum(seeds[1:]) / max(len(seeds) - 1, 1), 2),
           "total_s": round(time.perf_counter() - T0, 2)}
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(a.out).write_text(json.dumps(out, indent=1))
    print(json.dumps({k: v for k, v in out.items() if k not in ("machine", "laps_s")}))
    return out


if __name__ == "__main__":
    main()
