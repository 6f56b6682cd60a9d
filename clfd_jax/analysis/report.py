"""Learning-curve figures and tables from learning-curve records (``clfd_jax.running.curves``' JSON format).

    python -m clfd_jax.analysis.report --title "ReachWithObstacleV0, AWAC" --out runs/awac.png \\
        shared=docs/data/awac-vanilla-reach_v0-cpu/awac.json paper=docs/data/awac-vanilla-reach_v0-cpu/awac_vanilla.json

Plots the mean success rate vs env steps (min-max band over seeds) per label and prints a
Markdown table: final success (mean +- std over seeds), seeds converged and the median
convergence step (``clfd_jax.analysis.stats.convergence_step``), first step at >= 95 %.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

from clfd_jax.analysis import plots, stats


def load(path: str | pathlib.Path) -> dict:
    return json.loads(pathlib.Path(path).read_text())


def per_seed_curves(result: dict, grid: np.ndarray) -> np.ndarray:
    return np.stack([stats.success_at(r["env_steps_curve"], r["success_curve"], grid)
                     for r in result["seeds"].values()])


def summary_cells(result: dict) -> list[str]:
    """A record's table cells: seeds, final success (mean +- std), seeds converged and the median
    convergence step, seeds that reached 95 % and the median first step there."""
    seeds = list(result["seeds"].values())
    final = np.array([r["final_success"] for r in seeds])
    conv = [r["convergence_step"] for r in seeds if r["convergence_step"] is not None]
    first = [r.get("first_step_at_0.95") for r in seeds]
    first = [f for f in first if f is not None]

    def med(xs):
        return f"{int(np.median(xs)):,}" if xs else "-"

    return [str(len(seeds)), f"{final.mean():.2f} ± {final.std():.2f}", f"{len(conv)}/{len(seeds)}", med(conv),
            f"{len(first)}/{len(seeds)}", med(first)]


def mean_success_at(result: dict, steps: tuple[int, ...]) -> np.ndarray:
    """The mean over seeds of the success at each of ``steps`` (the curves' speed, which final
    success hides when every method solves the task)."""
    return per_seed_curves(result, np.asarray(steps, float)).mean(axis=0)


def table_row(label: str, result: dict) -> str:
    return "| " + " | ".join([label, *summary_cells(result)]) + " |"


TABLE_HEAD = ("| method | seeds | final success | converged | median convergence step | reached 95 % "
              "| median first step at 95 % |\n"
              "|---|---|---|---|---|---|---|")


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="label=path/to/learning_curve.json")
    p.add_argument("--out", required=True, help="figure path (.png)")
    p.add_argument("--title", default="")
    a = p.parse_args(argv)
    results = {}
    for item in a.runs:
        label, sep, path = item.partition("=")
        if not sep:
            raise SystemExit(f"error: {item!r} must look like label=path.json")
        results[label] = load(path)
    end = max(max(r["env_steps"] for r in res["seeds"].values()) for res in results.values())
    grid = np.linspace(0, end, 200)
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    plots.learning_curves({k: (grid, per_seed_curves(v, grid)) for k, v in results.items()}, a.out, a.title)
    table = "\n".join([TABLE_HEAD, *(table_row(k, v) for k, v in results.items())])
    print(table)
    return table


if __name__ == "__main__":
    main()
