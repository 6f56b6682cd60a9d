"""Curve statistics shared by the runner, the benchmarks and the comparison plots."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

CONVERGENCE_WINDOW = 10_000  # env steps (the paper: "over 10 x 10^3 consecutive steps")
CONVERGENCE_TOLERANCE = 0.05  # success-rate spread allowed inside the window
# A success rate is a count over evaluation episodes, k / N, recorded in float32 and read as float64,
# so a difference of two levels is off its exact value by up to ~1e-7: 1.00 - 0.95 is
# 0.05000000000000004 in float64 and 0.0500000119 in float32, above 0.05. Levels are compared with
# this slack: two exact k/N differences that differ at all differ by at least 1 / (20 N) from a
# tolerance of 1/20 (and by at least 1 / N between themselves), so for N < 50,000 episodes the slack
# admits exactly the differences that are <= the tolerance in exact arithmetic, and no other.
LEVEL_SLACK = 1e-6
# A level of at most this is failure in the paper's words ("fails", "~0 %": 2 of 20 evaluation
# episodes): a curve settled there has not converged to anything a claim about convergence means.
FAILED_LEVEL = 0.10
# The label of clfd's curves re-read on an x-axis of training and demo steps only (its curriculum
# evaluations taken off; ``reproduce.with_training_axis``), a method key beside the methods' own.
TRAINING_AXIS = "clfd, x: training steps"


def at_most(x, bound: float):
    """``x <= bound`` for success rates or their differences, exact for k/N levels (``LEVEL_SLACK``)."""
    return np.asarray(x) <= bound + LEVEL_SLACK


def at_least(x, bound: float):
    """``x >= bound`` for success rates, exact for k/N levels (``LEVEL_SLACK``): 0.95 recorded in
    float32 (0.949999988) is at least 0.95."""
    return np.asarray(x) >= bound - LEVEL_SLACK


def _settled(steps: np.ndarray, succ: np.ndarray, i: int, window: int, tolerance: float) -> bool:
    """Whether the curve from evaluation i on stays within ``tolerance`` (max - min) over
    [steps[i], steps[i] + window] and within ``tolerance`` of that window's mean to its end."""
    inside = (steps >= steps[i]) & (steps <= steps[i] + window)
    return bool(at_most(np.ptp(succ[inside]), tolerance)
                and np.all(at_most(np.abs(succ[i:] - succ[inside].mean()), tolerance)))


def convergence_step(
    env_steps: Sequence[float], success: Sequence[float], window: int = CONVERGENCE_WINDOW,
    tolerance: float = CONVERGENCE_TOLERANCE,
) -> int | None:
    """First evaluation step t after which the success rate stays within ``tolerance``
    (max - min) over [t, t + window] and stays there to the end of the curve, at a level (its
    mean from t to the end) above ``FAILED_LEVEL``; None if the curve never settles, settles only
    at a failing level, or is shorter than ``window`` past t.

    The paper's "variance within 5 % over 10k consecutive steps", read as the spread, held to the
    end so a plateau before a collapse does not count. Rates are k/N counts compared exactly
    (``LEVEL_SLACK``: 0.95 / 1.00 alternating has settled). A curve settled at a failing level
    would "converge" at its first evaluation, and no claim's "converges" means failing."""
    steps, succ = np.asarray(env_steps, float), np.asarray(success, float)
    for i in range(len(steps)):
        if steps[-1] - steps[i] < window:
            return None
        if _settled(steps, succ, i, window, tolerance) and not at_most(succ[i:].mean(), FAILED_LEVEL):
            return int(steps[i])
    return None


def converged_level(env_steps: Sequence[float], success: Sequence[float], window: int = CONVERGENCE_WINDOW,
                    tolerance: float = CONVERGENCE_TOLERANCE) -> float | None:
    """The level a curve converged to: its mean success from ``convergence_step`` to the end
    (None where it did not converge)."""
    t = convergence_step(env_steps, success, window, tolerance)
    if t is None:
        return None
    steps, succ = np.asarray(env_steps, float), np.asarray(success, float)
    return float(succ[steps >= t].mean())


def convergence_note(
    env_steps: Sequence[float], success: Sequence[float], window: int = CONVERGENCE_WINDOW,
    tolerance: float = CONVERGENCE_TOLERANCE,
) -> str | None:
    """Why ``convergence_step`` is None for this curve, in words (None when it converged)."""
    if convergence_step(env_steps, success, window, tolerance) is not None:
        return None
    steps, succ = np.asarray(env_steps, float), np.asarray(success, float)
    if not len(steps):
        return "no evaluation"
    if not np.any(succ > 0):
        return "the success rate stayed at 0"
    # the longest settled end of the curve: its last evaluations within the tolerance
    i = len(steps) - 1
    while i > 0 and at_most(np.ptp(succ[i - 1:]), tolerance):
        i -= 1
    settled = int(steps[-1] - steps[i])
    level = succ[i:].mean()
    if settled >= window and at_most(level, FAILED_LEVEL):
        return (f"settled at success {level:.2f} for the last {settled} env steps: at most {FAILED_LEVEL:.2f}, "
                f"a failing level, not converged")
    if settled < window:
        return (f"settled at success {level:.2f} for the last {settled} env steps only, less than the {window}-step "
                f"window (a longer run, run.total_env_steps, can show it converged)" if settled > 0 else
                f"the last evaluation differs from the one before by more than {tolerance:g}: not settled")
    return f"the success rate never stayed within {tolerance:g} over {window} env steps up to the end"


def success_at(env_steps: Sequence[float], success: Sequence[float], grid: Sequence[float]) -> np.ndarray:
    """The success rate of the last evaluation at or before each grid step (NaN before the
    first and after the last evaluation, so a shorter run is not extended)."""
    steps, succ, grid = np.asarray(env_steps, float), np.asarray(success, float), np.asarray(grid, float)
    idx = np.searchsorted(steps, grid, side="right") - 1
    return np.where((idx >= 0) & (grid <= steps[-1]), succ[np.clip(idx, 0, None)], np.nan)
