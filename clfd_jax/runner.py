"""One training run on the host: demo pool, trainer, evaluation schedule, logs, progress bar.

The jitted work is all in ``Trainer.iteration`` / ``Trainer.evaluate``; this loop only decides
when to evaluate (every ``run.eval_every`` env steps), writes ``metrics.jsonl`` (+ TensorBoard),
shows progress and stops at ``run.total_env_steps``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import time
from typing import Any

import jax

from clfd_jax import analysis
from clfd_jax.config import Config, run_name, save_config
from clfd_jax.metrics_log import MetricsLog
from clfd_jax.trainer import Trainer
from envs import demo_pool
from envs.trajectory import Trajectory


class TrainingDiverged(RuntimeError):
    """Losses became NaN or infinite."""


def load_pool(cfg: Config, env, key: jax.Array) -> Trajectory:
    """The task's demo pool: loaded from ``demos.pool_path``, or built with the oracle."""
    D = cfg.demos
    if D.pool_path:
        return demo_pool.load(D.pool_path, env)
    return demo_pool.build(env, key, D.pool_size, D.noise, D.speed)


def _postfix(m: dict[str, Any], success: float) -> dict[str, str]:
    fix = {"success": f"{success:.2f}", "critic": f"{float(m['critic_loss']):.3g}"}
    if "stage" in m:  # curriculum methods
        fix["stage"] = f"{int(m['stage'])}/{int(m['base_length'])}"
        fix["cands"] = str(int(m["candidates"]))
        fix["queries"] = str(int(m["n_queried"]))
    return fix


def run(cfg: Config, progress: bool = True, trainer: Trainer | None = None) -> dict[str, Any]:
    """Trains one run to ``run.total_env_steps``; writes config, metrics, summary; returns the
    summary. Pass the ``trainer`` of an earlier run whose config differs only in ``run.*``
    (e.g. another seed) to reuse its compiled functions."""
    from tqdm import tqdm

    out_dir = pathlib.Path(cfg.run.out_dir) / run_name(cfg)
    out_dir.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out_dir / "config.yaml")
    if trainer is None or dataclasses.replace(trainer.cfg, run=cfg.run) != cfg:
        trainer = Trainer(cfg)
    k_pool, k_init = jax.random.split(jax.random.PRNGKey(cfg.run.seed))
    state = trainer.init(k_init, load_pool(cfg, trainer.env, k_pool))
    log = MetricsLog(out_dir)
    total, every = cfg.run.total_env_steps, cfg.run.eval_every
    bar = tqdm(total=total, unit="step", disable=not progress, dynamic_ncols=True)
    t0, next_eval, evals = time.perf_counter(), 0, []

    def evaluate():
        nonlocal state
        state, m = trainer.evaluate(state)
        row = {"env_steps": state.env_steps, **m, "wall_s": time.perf_counter() - t0}
        evals.append(log.write("eval", row))

    try:
        while int(state.env_steps) < total:
            if int(state.env_steps) >= next_eval:
                evaluate()
                next_eval = (int(state.env_steps) // every + 1) * every
            before = int(state.env_steps)
            state, m = trainer.iteration(state, trainer.hp)
            m = jax.device_get(m)
            if not m["finite"] >= 1.0:
                raise TrainingDiverged(
                    f"AWAC losses became NaN/inf between env steps {before} and {int(m['env_steps'])}; lower "
                    f"learner.actor_lr / learner.critic_lr or raise learner.lam, then rerun "
                    f"(metrics so far: {out_dir / 'metrics.jsonl'})"
                )
            log.write("train", m)
            bar.update(min(int(m["env_steps"]), total) - bar.n)
            bar.set_postfix(_postfix(m, evals[-1]["success_rate"] if evals else math.nan), refresh=False)
        evaluate()
    finally:
        bar.close()
        log.close()
    summary = {
        "run": run_name(cfg), "task": cfg.env.task, "method": cfg.method.name, "seed": cfg.run.seed,
        "env_steps": int(state.env_steps), "final_success": evals[-1]["success_rate"],
        "best_success": max(e["success_rate"] for e in evals),
        "convergence_step": analysis.convergence_step([e["env_steps"] for e in evals], [e["success_rate"] for e in evals]),
        "wall_s": round(time.perf_counter() - t0, 1),
        "out_dir": str(out_dir), **trainer.method.artifacts(state, out_dir),
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
