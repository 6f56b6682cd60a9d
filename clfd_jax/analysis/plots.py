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
        sc = ax.scatter(q[:, 0], q[:, 1], c=order, cmap="viridis", s=60, edgecolors="k", zorder=3,
                        label="queried starts")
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


def learning_curves(curves: Mapping[str, tuple[Sequence[float], np.ndarray]], path: str | pathlib.Path,
                    title: str) -> None:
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


def _training_axis(evals: Sequence[Mapping], iterations: Sequence[Mapping]) -> np.ndarray:
    """Each evaluation's env step less the curriculum-evaluation steps counted by then: the
    budget axis of training and demo steps only."""
    steps = np.array([r["env_steps"] for r in iterations], float)
    spent = np.array([r["curriculum_eval_steps"] for r in iterations], float)
    out = []
    for e in evals:
        j = np.searchsorted(steps, e["env_steps"], side="right") - 1
        out.append(e["env_steps"] - (spent[j] if j >= 0 else 0.0))
    return np.asarray(out)


def curriculum_trace(spec, rows: Sequence[Mapping], path: str | pathlib.Path, w: float,
                     title: str | None = None) -> None:
    """A clfd run's curriculum beside its learning curve, from its ``metrics.jsonl`` rows: the
    evaluation success on both budget axes; per iteration the base-demo and query-demo stages
    (g / T_b, g~ / T_b), the queries and removals; every candidate's distance to the goal
    coloured by its success rate q (the curriculum moving back from the goal shows as rising
    distances of the candidates at the edge, 0 < q < w); and the share of env steps spent on
    candidate evaluation."""
    evals = [r for r in rows if r["kind"] == "eval"]
    its = [r for r in rows if r["kind"] == "train" and "stage" in r]
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    _success_panel(axes[0, 0], evals, its)
    if its:
        _stages_panel(axes[0, 1], its)
        _candidates_panel(fig, axes[1, 0], spec, its, w)
        _cost_panel(axes[1, 1], its)
    fig.suptitle(title or f"{spec.name}: curriculum trace")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _success_panel(ax, evals: Sequence[Mapping], its: Sequence[Mapping]) -> None:
    """The evaluation success against all simulated steps and, given iterations, the training axis."""
    x_all = np.array([r["env_steps"] for r in evals], float)
    success = np.array([r["success_rate"] for r in evals], float)
    ax.plot(x_all, success, marker="o", ms=3, label="all simulated steps")
    if its:
        ax.plot(_training_axis(evals, its), success, marker="s", ms=3, ls="--", label="training and demo steps only")
    ax.set_xlabel("env steps")
    ax.set_ylabel("evaluation success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("learning curve (evaluation protocol)")


def _stages_panel(ax, its: Sequence[Mapping]) -> None:
    """Per iteration: both stages over T_b, the queries and removals, the active candidates."""
    k = np.arange(1, len(its) + 1)
    T = np.array([r["base_length"] for r in its], float)
    ax.plot(k, np.array([r["stage"] for r in its]) / T, label="base-demo stage g / T_b")
    ax.plot(k, np.array([r["query_stage"] for r in its]) / T, ls="--", label="query stage g~ / T_b")
    q = [i for i, r in zip(k, its) if r.get("queried")]
    ax.plot(q, np.full(len(q), 1.04), "v", color="tab:red", label=f"query ({len(q)})")
    rm = [i for i, r in zip(k, its) if r.get("removed")]
    ax.plot(rm, np.full(len(rm), -0.04), "^", color="tab:green", label=f"candidate removed ({len(rm)})")
    ax2 = ax.twinx()
    ax2.step(k, [r["candidates"] for r in its], where="post", color="0.5", lw=1)
    ax2.set_ylabel("active candidates", color="0.5")
    ax.set_xlabel("iteration")
    ax.set_ylim(-0.08, 1.08)
    ax.legend(fontsize=7, loc="center right")
    ax.set_title("stages, queries, removals")


def _candidates_panel(fig, ax, spec, its: Sequence[Mapping], w: float) -> None:
    """Every evaluated candidate's distance to the goal per iteration, coloured by its success q."""
    k = np.arange(1, len(its) + 1)
    goal = np.asarray(spec.goal[:2])
    if "candidate_xy" in its[0]:
        pts = [(i, np.linalg.norm(np.asarray(xy) - goal), o, s)
               for i, r in zip(k, its)
               for xy, o, s in zip(r["candidate_xy"], r["candidate_origin"], r["candidate_success"]) if o >= 0]
        it, dist, origin, q = (np.array(v, float) for v in zip(*pts)) if pts else (np.zeros(0),) * 4
        q = np.nan_to_num(q, nan=0.0)
        for o, marker, name in ((0, "o", "from the base demo"), (1, "*", "from a query"),
                                (2, "s", "start-line segment")):
            m = origin == o
            if o == 2 and not m.any():  # only the in-place base candidate becomes one
                continue
            sc = ax.scatter(it[m], dist[m], c=q[m], cmap="RdYlGn", vmin=0, vmax=1, marker=marker,
                            s=70 if o == 1 else 25, edgecolors="k", linewidths=0.3, label=name)
        fig.colorbar(sc, ax=ax, label=f"candidate success q (removed at q' >= w = {w})")
        ax.legend(fontsize=7)
    start = np.linalg.norm(np.array([spec.start_x, 0.0]) - goal)
    ax.axhline(start, color="tab:blue", ls=":", lw=1, label="start line (centre)")
    ax.set_xlabel("iteration")
    ax.set_ylabel("candidate centre's distance to the goal [m]")
    ax.set_title("candidates as evaluated each iteration")


def _cost_panel(ax, its: Sequence[Mapping]) -> None:
    """The share of env steps spent on candidate evaluation, against env steps."""
    steps = np.array([r["env_steps"] for r in its], float)
    ax.plot(steps, np.array([r["curriculum_eval_steps"] for r in its]) / np.maximum(steps, 1))
    ax.set_xlabel("env steps")
    ax.set_ylabel("share of env steps on curriculum evaluation")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.set_title("cost of the curriculum")
