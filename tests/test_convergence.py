"""The convergence rule on committed curves: success rates are k/N counts, so levels 0.05 apart
are within the tolerance whatever float rounding did to them, and a curve settled at a failing
level has not converged."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from clfd_jax.analysis import stats

DATA = pathlib.Path(__file__).resolve().parents[1] / "docs" / "data"
H100 = DATA / "reproduce-shared-h100" / "sweeps"


def _points(path: pathlib.Path) -> dict[int, dict]:
    return {p["run.seed"]: p for p in map(json.loads, path.read_text().splitlines())}


def test_a_seed_at_0_95_to_1_00_for_50k_env_steps_converges():
    """H100 EARLY, ReachV0, seed 6: every evaluation from 10.1k to 60.1k is 0.95 or 1.00 (as
    float32, 0.949999988 and 1.0: a spread of 0.0500000119, above a bare 0.05)."""
    p = _points(H100 / "reach_v0_early" / "points.jsonl")[6]
    steps, succ = np.array(p["env_steps_curve"]), np.array(p["success_curve"])
    tail = succ[steps >= 10_061]
    assert len(tail) == 51 and set(np.round(tail, 2)) == {0.95, 1.0} and np.ptp(tail) > 0.05
    assert stats.convergence_step(steps, succ) == 10_061
    assert stats.converged_level(steps, succ) == pytest.approx(np.mean(tail))
    assert stats.convergence_note(steps, succ) is None


def test_a_curve_alternating_0_00_and_0_05_does_not_converge():
    """CPU AWAC, ReachV0, paper protocol before the offline phase, seed 2: ten evaluations at 0.00
    or 0.05 over 20.7k env steps. Settled within the tolerance, at a failing level: without the
    level's check it would converge at its first evaluation."""
    p = _points(DATA / "reproduce-paper-cpu-3seeds" / "sweeps" / "reach_v0_awac" / "points.jsonl")[2]
    steps, succ = p["env_steps_curve"], p["success_curve"]
    assert set(np.round(succ, 2)) == {0.0, 0.05} and steps[-1] - steps[0] >= stats.CONVERGENCE_WINDOW
    assert stats.at_most(np.ptp(succ), stats.CONVERGENCE_TOLERANCE)  # settled by the spread alone
    assert stats.convergence_step(steps, succ) is None
    assert "a failing level, not converged" in stats.convergence_note(steps, succ)


@pytest.mark.parametrize("method, converged", [("clfd", 6), ("early", 10), ("awac", 8), ("ddpgfd_bc", 9)])
def test_the_h100_reach_v0_converged_counts(method, converged):
    """Seeds converged of the committed 10-seed sweeps (the bare float test gave 6, 9, 8, 7)."""
    points = _points(H100 / f"reach_v0_{method}" / "points.jsonl").values()
    got = [stats.convergence_step(p["env_steps_curve"], p["success_curve"]) for p in points]
    assert sum(c is not None for c in got) == converged


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_k_over_n_levels_compare_exactly(dtype):
    steps = np.arange(0, 30_001, 1000)
    level = lambda k: dtype(k) / dtype(20)  # noqa: E731 (k of 20 evaluation episodes)
    alternating = np.array([level(19 + i % 2) for i in range(len(steps))])  # 0.95, 1.00, ...
    assert stats.convergence_step(steps, alternating) == 0
    wider = np.array([level(18 + 2 * (i % 2)) for i in range(len(steps))])  # 0.90, 1.00: 0.10 apart
    assert stats.convergence_step(steps, wider) is None
    assert stats.at_least(level(19), 0.95) and not stats.at_least(level(18), 0.95)
    assert stats.at_most(level(2), stats.FAILED_LEVEL) and not stats.at_most(level(3), stats.FAILED_LEVEL)


def test_a_curve_settled_just_above_the_failing_level_converges():
    steps = np.arange(0, 20_001, 1000)
    assert stats.convergence_step(steps, [0.15] * len(steps)) == 0
    assert stats.convergence_step(steps, [0.10] * len(steps)) is None
    assert stats.convergence_step(steps, [0.0] * len(steps)) is None
