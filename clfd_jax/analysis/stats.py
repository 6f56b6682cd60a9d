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
    while i > 0 and np.ptp(succ[i - 1:]) <= tolerance:
        i -= 1
    settled = int(steps[-1] - steps[i])
    if settled < window:
        level = f"at success {succ[i:].mean():.2f} " if succ[-1] > 0 else "at 0 "
        return (f"settled {level}for the last {settled} env steps only, less than the {window}-step window "
                f"(a longer run, run.total_env_steps, can show it converged)" if settled > 0 else
                f"the last evaluation differs from the one before by more than {tolerance:g}: not settled")
    if succ[-1] == 0:
        return "settled at 0 success: nothing learned"
    return f"the success rate never stayed within {tolerance:g} over {window} env steps up to the end"


def success_at(env_steps: Sequence[float], success: Sequence[float], grid: Sequence[float]) -> np.ndarray:
    """The success rate of the last evaluation at or before each grid step (NaN before the
    first and after the last evaluation, so a shorter run is not extended)."""
    steps, succ, grid = np.asarray(env_steps, float), np.asarray(success, float), np.asarray(grid, float)
    idx = np.searchsorted(steps, grid, side="right") - 1
    return np.where((idx >= 0) & (grid <= steps[-1]), succ[np.clip(idx, 0, None)], np.nan)
