"""Several seeds of one config, one after another in one process, as a learning-curve record.

Seeds share one compiled ``Trainer`` (the first run's wall time includes compilation). The
record (JSON-ready dict) holds, per seed, the evaluation curve (env steps, success rate, wall
time), the run summary and the first env step at which the success rate reached ``target``;
``clfd_jax.analysis.report`` turns records into figures and tables.
"""

from __future__ import annotations

import json
import pathlib
import platform
import time

import jax

from clfd_jax.analysis import stats
from clfd_jax.config import load_config, run_name
from clfd_jax.core.trainer import Trainer
from clfd_jax.running import metrics_log, runner


def first_reaching(steps, success, target: float):
    """The first step whose success is at least ``target``, compared as k/N levels
    (``stats.at_least``: 0.95 recorded in float32 counts), or None."""
    hits = [s for s, q in zip(steps, success) if stats.at_least(q, target)]
    return hits[0] if hits else None


def run_seeds(config: str, seeds: list[int], overrides: list[str], out: pathlib.Path | None = None,
              target: float = 0.95, progress: bool = False) -> dict:
    """Runs ``config`` + ``overrides`` for each seed; rewrites ``out`` (JSON) after every seed.

    Seeds already recorded in ``out`` are kept, not rerun; a seed whose run folder holds a
    checkpoint (an interrupted run) is resumed from it."""
    record = {
        "machine": {"host": platform.node(), "backend": jax.default_backend(), "device": jax.devices()[0].device_kind},
        "config": config, "overrides": overrides, "seeds": {},
    }
    if out is not None and out.exists():
        old = json.loads(out.read_text())
        if (old["config"], old["overrides"]) != (config, overrides):
            raise ValueError(
                f"{out} records {old['config']} with overrides {old['overrides']}, not {config} with {overrides}; "
                f"write to another file (or delete it) to start a new record"
            )
        record["seeds"] = old["seeds"]
    trainer = None
    for seed in seeds:
        if str(seed) in record["seeds"]:
            continue
        cfg = load_config(config, [*overrides, f"run.seed={seed}"], unread="ignore")  # overrides shared by methods
        trainer = trainer or Trainer(cfg)
        t = time.perf_counter()
        resume = runner.has_checkpoint(pathlib.Path(cfg.run.out_dir) / run_name(cfg))
        summary = runner.run(cfg, progress=progress, trainer=trainer, resume=resume)
        evals = metrics_log.read(pathlib.Path(summary["out_dir"]) / "metrics.jsonl", "eval")
        steps, succ = [e["env_steps"] for e in evals], [e["success_rate"] for e in evals]
        record["seeds"][str(seed)] = {
            **summary, "wall_s": time.perf_counter() - t, "env_steps_curve": steps, "success_curve": succ,
            "wall_curve": [e["wall_s"] for e in evals], f"first_step_at_{target}": first_reaching(steps, succ, target),
        }
        print(json.dumps({k: v for k, v in record["seeds"][str(seed)].items() if not k.endswith("curve")}), flush=True)
        if out is not None:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(record, indent=1))
    return record
