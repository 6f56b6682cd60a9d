"""Curve statistics shared by the runner, the benchmarks and the comparison plots."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

CONVERGENCE_WINDOW = 10_000  # env steps (the paper: "over 10 x 10^3 consecutive steps")
CONVERGENCE_TOLERANCE = 0.05  # success-rate spread allowed inside the window
# The label of clfd's curves re-read on an x-axis of training and demo steps only (its curriculum
# evaluations taken off; ``reproduce.with_training_axis``), a method key beside the methods' own.
TRAINING_AXIS = "clfd, x: training steps"


def convergence_step(
    env_steps: Sequence[float], success: Sequence[float], window: int = CONVERGENCE_WINDOW,
    tolerance: float = CONVERGENCE_TOLERANCE,
) -> int | None:
    """First evaluation step t after which the success rate stays within ``tolerance``
    (max - min) over [t, t + window] and stays there to the end of the curve; None if the
    curve never settles or is shorter than ``window`` past t.

    The paper says "variance within 5 % over 10k consecutive steps"; we read it as the spread,
    and require the settled level to hold to the end so that a lucky plateau before a
    collapse does not count. A curve that settles at 0 success has not converged (it would
    otherwise "converge" at its first evaluation)."""
    steps, succ = np.asarray(env_steps, float), np.asarray(success, float)
    for i in range(len(steps)):
        if steps[-1] - steps[i] < window:
            return None
        inside = (steps >= steps[i]) & (steps <= steps[i] + window)
        if np.ptp(succ[inside]) <= tolerance and np.all(np.abs(succ[i:] - succ[inside].mean()) <= tolerance):
            return int(steps[i]) if np.any(succ[i:] > 0) else None  # settled at 0: nothing learned
    return None


def success_at(env_steps: Sequence[float], success: Sequence[float], grid: Sequence[float]) -> np.ndarray:
    """The success rate of the last evaluation at or before each grid step (NaN before the
    first and after the last evaluation, so a shorter run is not extended)."""
    steps, succ, grid = np.asarray(env_steps, float), np.asarray(success, float), np.asarray(grid, float)
    idx = np.searchsorted(steps, grid, side="right") - 1
    return np.where((idx >= 0) & (grid <= steps[-1]), succ[np.clip(idx, 0, None)], np.nan)
