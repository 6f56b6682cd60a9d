"""Learning-curve benchmark: one config, several seeds, success rate vs env steps.

    python bench/learning_curve.py --config configs/reach_v0/clfd.yaml --seeds 0,1,2,3,4 \\
        --out bench/results/clfd_reach_v0.json [section.key=value ...]

Seeds run one after another in one process and share one compiled ``Trainer`` (the first
run's wall time includes compilation, later ones do not). Writes, per seed, the evaluation
curve (env steps, success rate, wall time), the final and best success, the convergence step
(``clfd_jax.analysis.convergence_step``) and the first env step at which the success rate
reached ``--target`` (default 0.95); plus the mean curve on a common grid and the machine.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # `python bench/learning_curve.py` from the repo root
    sys.path.insert(0, str(ROOT))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from clfd_jax import analysis, metrics_log, runner  # noqa: E402
from clfd_jax.config import load_config  # noqa: E402
from clfd_jax.trainer import Trainer  # noqa: E402


def first_reaching(steps, success, target):
    hits = [s for s, q in zip(steps, success) if q >= target]
    return hits[0] if hits else None


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True)
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--target", type=float, default=0.95)
    p.add_argument("--out", required=True)
    p.add_argument("overrides", nargs="*")
    a = p.parse_args(argv)
    seeds = [int(s) for s in a.seeds.split(",")]
    out = pathlib.Path(a.out)
    result = {
        "machine": {"host": platform.node(), "backend": jax.default_backend(), "device": jax.devices()[0].device_kind},
        "config": a.config, "overrides": a.overrides, "seeds": {},
    }
    trainer = None
    for seed in seeds:
        cfg = load_config(a.config, [*a.overrides, f"run.seed={seed}"])
        t = time.perf_counter()
        trainer = trainer or Trainer(cfg)
        summary = runner.run(cfg, progress=False, trainer=trainer)
        evals = metrics_log.read(pathlib.Path(summary["out_dir"]) / "metrics.jsonl", "eval")
        steps = [e["env_steps"] for e in evals]
        succ = [e["success_rate"] for e in evals]
        result["seeds"][seed] = {
            **summary, "wall_s": time.perf_counter() - t, "env_steps_curve": steps, "success_curve": succ,
            "wall_curve": [e["wall_s"] for e in evals], f"first_step_at_{a.target}": first_reaching(steps, succ, a.target),
        }
        print(json.dumps({k: v for k, v in result["seeds"][seed].items() if not k.endswith("curve")}), flush=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1))
    grid = np.arange(0, cfg.run.total_env_steps + 1, cfg.run.eval_every)
    curves = np.stack([analysis.success_at(r["env_steps_curve"], r["success_curve"], grid) for r in result["seeds"].values()])
    result["grid"] = grid.tolist()
    result["mean_curve"] = np.nanmean(curves, axis=0).tolist()
    result["min_curve"] = np.nanmin(curves, axis=0).tolist()
    result["max_curve"] = np.nanmax(curves, axis=0).tolist()
    out.write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
