"""A sweep point and the ``train.py`` run of its config, over a run long enough to learn.

Over short runs the two programs agree bitwise (tests/test_sweep.py). Over longer ones they
are the same computation up to float rounding: the sweep runs its points vmapped in one
``lax.scan`` program, the runner jits one iteration at a time, XLA rounds the two a hair apart
and learning amplifies the hair (docs/ARCHITECTURE.md, "A sweep point and train.py"). This test
bounds what that can do: over 8 seeds of a run that learns, the paired difference of the two
programs' learning curves (mean success over the evaluations) is equivalent to zero within
+-0.2 by a paired TOST at alpha 0.05 (its 90 % confidence interval lies inside the margin).
Measured (2-core CPU): per-seed differences up to 0.31 either way, 90 % CI [-0.158, 0.078]: a
sweep point is another draw of the run, not the same one, and its mean over seeds agrees.
A real disagreement (a knob the sweep reads differently, a schedule off by an iteration)
shifts every seed the same way and leaves the interval. 4.5 min (warm compile cache) to 12 min on 2 cores: -m slow."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
import yaml
from scipy import stats

from clfd_jax.analysis.sweep_report import read_points
from clfd_jax.config import load_config, paper_setting
from clfd_jax.core.grid import load_grid
from clfd_jax.running import metrics_log, runner, sweep

SEEDS = list(range(8))
MARGIN = 0.2  # success-rate points of the curve's mean, either way
# AWAC on its shared learner with 2x64 networks: learns ReachWithObstacleV0 within 6k env steps.
OVERRIDES = ["method.protocol=shared", "learner.policy_hidden=[64,64]", "learner.critic_hidden=[64,64]",
             "learner.batch_size=256", "learner.buffer_capacity=20000", "demos.pool_size=20",
             "run.total_env_steps=6000", "run.eval_every=1000", "run.eval_episodes=20"]


@pytest.mark.slow
def test_sweep_and_train_py_learn_the_same_curves_within_a_bound(tmp_path):
    doc = {"overrides": [*paper_setting("reach_v0", "awac"), *OVERRIDES], "grid": {"run.seed": SEEDS}}
    (tmp_path / "grid.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    grid = load_grid(tmp_path / "grid.yaml")
    summary = sweep.run_sweep(grid, tmp_path / "sweeps", n_devices=4, progress=False)
    points = read_points(pathlib.Path(summary["out_dir"]))

    trainer, curves = None, []
    for point, rec in zip(grid.points(), points):
        cfg = load_config(grid.config,
                          [*grid.point_overrides(point), f"run.out_dir={tmp_path}", f"run.name={rec['name']}"])
        trainer = runner.Trainer(cfg) if trainer is None else trainer
        runner.run(cfg, progress=False, trainer=trainer)
        evals = metrics_log.read(tmp_path / rec["name"] / "metrics.jsonl", "eval")
        assert evals[0]["success_rate"] == rec["success_curve"][0]  # the same untrained policy
        curves.append(([e["success_rate"] for e in evals], rec["success_curve"]))

    single = np.array([np.mean(a) for a, _ in curves])
    swept = np.array([np.mean(b) for _, b in curves])
    assert np.mean([a[-1] for a, _ in curves]) >= 0.3, "the runs must learn for the bound to say anything"
    d = single - swept
    half = stats.t.ppf(0.95, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d)) if d.any() else 0.0
    lo, hi = d.mean() - half, d.mean() + half
    assert -MARGIN < lo and hi < MARGIN, (
        f"train.py minus sweep, mean success over the curve per seed: {np.round(d, 3).tolist()}; 90 % CI "
        f"[{lo:.3f}, {hi:.3f}] is not inside +-{MARGIN}")
