"""A finished sweep's outputs: ``points.jsonl``, the tidy table, one figure per swept knob.

``table.csv`` has one row per grid point (its knobs, final / best success, convergence step,
the env step where its losses became NaN/inf if they did); ``table.md`` groups the points over
seeds (mean and std of the final success, median convergence step, how many seeds converged
and how many diverged). ``<knob>.png`` plots final success and
convergence step against one knob, one line per setting of the other non-seed knobs, error
bars over seeds; ``curves.png`` has the mean learning curve of every setting.
"""

from __future__ import annotations

import csv
import json
import pathlib
from collections import defaultdict

import numpy as np

from clfd_jax.analysis import stats

SEED = "run.seed"


def write_points(out: pathlib.Path, points: list[dict]) -> None:
    with open(out / "points.jsonl", "w") as f:
        for p in points:
            f.write(json.dumps(p, allow_nan=False) + "\n")  # strict JSON: an undefined value is null


def read_points(out: pathlib.Path) -> list[dict]:
    return [json.loads(line) for line in (out / "points.jsonl").read_text().splitlines() if line.strip()]


def _knobs(grid) -> list[str]:
    return [k for k, _ in grid.axes]


def settings(grid, points: list[dict]) -> dict[tuple, list[dict]]:
    """Points grouped by their non-seed knobs (the seeds of one setting together)."""
    keys = [k for k in _knobs(grid) if k != SEED]
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for p in points:
        groups[tuple(p[k] for k in keys)].append(p)
    return dict(groups)


def _fmt(v) -> str:
    return "" if v is None else (f"{v:.3g}" if isinstance(v, float) else str(v))


def write_tables(out: pathlib.Path, grid, points: list[dict]) -> str:
    knobs = _knobs(grid)
    cols = [*knobs, "final_success", "best_success", "convergence_step", "env_steps", "diverged_at_step"]
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for p in points:
            w.writerow([p.get(c) for c in cols])
    keys = [k for k in knobs if k != SEED]
    lines = [f"| {' | '.join(keys)} | seeds | final success (mean ± std) | convergence step (median) "
             "| converged | diverged |",
             "|" + "---|" * (len(keys) + 5)]
    for setting, group in settings(grid, points).items():
        final = np.array([p["final_success"] for p in group])
        conv = [p["convergence_step"] for p in group if p["convergence_step"] is not None]
        med = f"{np.median(conv):.0f}" if conv else "-"
        diverged = sum(p.get("diverged_at_step") is not None for p in group)
        lines.append(f"| {' | '.join(map(_fmt, setting))} | {len(group)} | {final.mean():.2f} ± {final.std():.2f} | "
                     f"{med} | {len(conv)}/{len(group)} | {diverged} |")
    text = "\n".join(lines) + "\n"
    (out / "table.md").write_text(text)
    return text


def write_knob_plots(out: pathlib.Path, grid, points: list[dict]) -> list[pathlib.Path]:
    """Final success and convergence step vs each swept (non-seed) knob."""
    from clfd_jax.analysis.plots import plt

    keys = [k for k in _knobs(grid) if k != SEED]
    groups = settings(grid, points)
    paths = []
    for j, knob in enumerate(keys):
        others = [k for k in keys if k != knob]
        other_values = sorted({tuple(s[i] for i, k in enumerate(keys) if k != knob) for s in groups})
        xs = [v for k, v in grid.axes if k == knob][0]
        fig, (ax_s, ax_c) = plt.subplots(1, 2, figsize=(10, 4))
        for ov in other_values:
            label = ", ".join(f"{k.split('.')[-1]}={v}" for k, v in zip(others, ov)) or "all"
            mean_s, std_s, med_c = [], [], []
            for x in xs:
                setting = list(ov)
                setting.insert(j, x)
                group = groups.get(tuple(setting), [])
                final = np.array([p["final_success"] for p in group], float)
                conv = np.array([np.nan if p["convergence_step"] is None else p["convergence_step"]
                                 for p in group], float)
                mean_s.append(final.mean() if len(final) else np.nan)
                std_s.append(final.std() if len(final) else np.nan)
                med_c.append(np.nanmedian(conv) if np.any(~np.isnan(conv)) else np.nan)
            ax_s.errorbar(xs, mean_s, yerr=std_s, marker="o", capsize=3, label=label)
            ax_c.plot(xs, med_c, marker="o", label=label)
        ax_s.set_ylabel("final success rate (mean ± std over seeds)")
        ax_s.set_ylim(-0.02, 1.02)
        ax_c.set_ylabel("convergence step (median over converged seeds)")
        if not any(p["convergence_step"] is not None for g in groups.values() for p in g):
            ax_c.text(0.5, 0.5, f"no run converged\n(success within {stats.CONVERGENCE_TOLERANCE:g} over "
                      f"{stats.CONVERGENCE_WINDOW} env steps\nup to the end of the run)",
                      transform=ax_c.transAxes, ha="center", va="center", color="0.4")
            ax_c.set_ylim(0, max([p["env_steps"] for p in points if p.get("env_steps")] or [1]))
        for ax in (ax_s, ax_c):
            ax.set_xlabel(knob)
            ax.grid(alpha=0.3)
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs):  # the knob's range, data or not
            lo, hi = min(xs), max(xs)
            pad = 0.05 * (hi - lo) if hi > lo else 0.5 * (abs(lo) or 1)
            ax_c.set_xlim(lo - pad, hi + pad)
        ax_s.legend(fontsize=7)
        fig.suptitle(f"sweep {grid.name}")
        fig.tight_layout()
        path = out / f"{knob.split('.')[-1]}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def write_curves(out: pathlib.Path, grid, points: list[dict]) -> pathlib.Path:
    from clfd_jax.analysis.plots import learning_curves

    keys = [k for k in _knobs(grid) if k != SEED]
    step_grid = np.unique(np.concatenate([p["env_steps_curve"] for p in points]))
    curves = {}
    for setting, group in settings(grid, points).items():
        label = ", ".join(f"{k.split('.')[-1]}={v}" for k, v in zip(keys, setting)) or "all"
        per_seed = np.stack([stats.success_at(p["env_steps_curve"], p["success_curve"], step_grid) for p in group])
        curves[label] = (step_grid, per_seed)
    path = out / "curves.png"
    learning_curves(curves, path, f"sweep {grid.name}")
    return path


def write_all(out: pathlib.Path, grid, points: list[dict], summary: dict) -> None:
    write_points(out, points)
    summary["table"] = write_tables(out, grid, points)
    summary["figures"] = [str(p) for p in [*write_knob_plots(out, grid, points), write_curves(out, grid, points)]]
    (out / "summary.json").write_text(json.dumps(summary, indent=2))


__all__ = ["write_all", "write_points", "read_points", "settings"]
