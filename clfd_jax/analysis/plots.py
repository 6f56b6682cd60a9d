"""Figures: the query trace of a curriculum run (like the paper's Fig. 5) and learning curves."""

from __future__ import annotations

import pathlib
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # files only: runs happen on servers without a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402


def _table(ax, spec) -> None:
    """Top view of a task: workspace, obstacles, goal disk, start line."""
    half = spec.start_area_half
    ax.add_patch(Rectangle((-half, -half), 2 * half, 2 * half, fill=False, ls=":", color="0.5"))
    for j, box in enumerate(spec.obstacles):
        (cx, cy, _), (hx, hy, _) = box.center, box.half
        ax.add_patch(Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color="0.3", label=None if j else "obstacle"))
    ax.add_patch(Circle(spec.goal[:2], spec.success_radius, color="tab:green", alpha=0.4, label="goal"))
    w = spec.start_half_width
    ax.plot([spec.start_x, spec.start_x], [-w, w], color="tab:blue", lw=3, alpha=0.4, label="start line (rho_0)")
    ax.set_xlim(-half - 0.02, half + 0.02)
    ax.set_ylim(-half - 0.02, half + 0.02)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def query_trace(spec, base_states: np.ndarray, base_length: int, query_starts: np.ndarray, path: str | pathlib.Path,
                title: str | None = None) -> None:
    """The base demo's path and the queried starts (key positions), numbered and coloured by order."""
    fig, ax = plt.subplots(figsize=(5, 5))
    _table(ax, spec)
    base = np.asarray(base_states)[: int(base_length) + 1, :2]
    ax.plot(base[:, 0], base[:, 1], "k.-", ms=3, lw=1, label="base demo")
    q = np.asarray(query_starts)
    q = q[~np.isnan(q[:, 0])]
    if len(q):
        order = np.arange(1, len(q) + 1)
        sc = ax.scatter(q[:, 0], q[:, 1], c=order, cmap="viridis", s=60, edgecolors="k", zorder=3, label="queried starts")
        for i, (x, y) in zip(order, q[:, :2]):
            ax.annotate(str(i), (x, y), textcoords="offset points", xytext=(5, 5), fontsize=8)
        if len(q) > 1:  # the numbers say the order too; the colour scale adds it at a glance
            fig.colorbar(sc, ax=ax, shrink=0.7, label="query order")
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title(title or f"{spec.name}: query trace")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_curve(env_steps: Sequence[float], success: Sequence[float], path: str | pathlib.Path, title: str,
              convergence_step: int | None = None, budget: int | None = None) -> None:
    """One run's learning curve: the evaluation success rate vs env steps, a marker per
    evaluation, the convergence step and the env-step budget as vertical lines when given."""
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(env_steps, success, marker="o", ms=3, label="evaluation success rate")
    if convergence_step is not None:
        ax.axvline(convergence_step, color="tab:green", ls="--", lw=1, label=f"converged at {convergence_step}")
    if budget is not None and len(env_steps) and env_steps[-1] > budget:
        ax.axvline(budget, color="0.5", ls=":", lw=1, label=f"budget {budget} (run.total_env_steps)")
    ax.set_xlabel("env steps")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


LINE_STYLES = ("-", "--", "-.", ":")


def _draw_curves(ax, curves: Mapping[str, tuple[Sequence[float], np.ndarray]]) -> None:
    """Mean and min-max band per label. A curve identical to an earlier one (drawn exactly on top
    of it) is dashed or dotted and says so in its label."""
    drawn: list[tuple[str, np.ndarray, np.ndarray]] = []
    for j, (label, (grid, per_seed)) in enumerate(curves.items()):
        per_seed = np.asarray(per_seed, float)
        # a grid point past any seed's end is NaN, drawn as a gap: a mean over the seeds still
        # running would pass for a mean over all of them (as the tables' "mean success at")
        mean, lo, hi = per_seed.mean(axis=0), per_seed.min(axis=0), per_seed.max(axis=0)
        n = per_seed.shape[0]
        text = f"{label} ({n} seed{'' if n == 1 else 's'})"
        same = [other for other, g, m in drawn
                if g.shape == np.shape(grid) and np.array_equal(g, grid) and np.array_equal(m, mean, equal_nan=True)]
        if same:
            text += f", same curve as {same[0]}"
        drawn.append((label, np.asarray(grid), mean))
        line, = ax.plot(grid, mean, ls=LINE_STYLES[len(same) and 1 + j % 3], label=text)  # a copy: dashed/dotted
        ax.fill_between(grid, lo, hi, color=line.get_color(), alpha=0.2)
    ax.set_xlabel("env steps")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def learning_curves(curves: Mapping[str, tuple[Sequence[float], np.ndarray]], path: str | pathlib.Path, title: str) -> None:
    """One line per label: the mean over seeds of success rate vs env steps, shaded min-max.
    ``curves[label] = (grid, per_seed)`` with ``per_seed`` of shape [seeds, len(grid)]."""
    fig, ax = plt.subplots(figsize=(6, 4))
    _draw_curves(ax, curves)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def learning_curve_panels(panels: Mapping[str, Mapping[str, tuple[Sequence[float], np.ndarray]]],
                          path: str | pathlib.Path) -> None:
    """``learning_curves`` for several tasks side by side (the paper's Fig. 3 layout): one
    panel per key of ``panels``."""
    n = len(panels)
    cols = min(n, 2)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 4 * rows), squeeze=False)
    for ax, (title, curves) in zip(axes.flat, panels.items()):
        _draw_curves(ax, curves)
        ax.set_title(title)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
