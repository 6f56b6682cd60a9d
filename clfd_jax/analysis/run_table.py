"""One table row per clfd run, read from its ``metrics.jsonl``: what it reached and what it spent.

    python -m clfd_jax.analysis.run_table RUN_DIR [RUN_DIR ...] [--budget 30000] [--w 0.7]

``--budget`` reads every run as if it had stopped at that many env steps (its rows up to the
first iteration that reaches it), so runs of different lengths compare at the same budget.
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np
import yaml

import envs
from clfd_jax.analysis.eval_cost import cost, run_rows

HEADER = ("| run | env steps | updates | candidate / post-update evaluation | stage g of T_b reached | "
          "farthest candidate at q >= w (cm from the goal) | queries | evaluation success: last, best | "
          "training success: best (env steps) |")


def within_budget(rows: list[dict], budget: float | None) -> list[dict]:
    """The rows a run would have written had it stopped at ``budget`` env steps (the iteration
    that crosses it included, as a run of that budget finishes its iteration)."""
    if budget is None:
        return rows
    kept = []
    for r in rows:
        kept.append(r)
        if r.get("kind") == "train" and r["env_steps"] >= budget:
            break
    end = kept[-1]["env_steps"]
    return kept + [r for r in rows[len(kept):] if r.get("kind") == "eval" and r["env_steps"] == end]


def farthest_mastered(train: list[dict], goal_xy: np.ndarray, w: float) -> float:
    """The largest distance from the goal of a candidate scored q >= w (0: none was): how far back
    from the goal the learner has mastered, whichever rule placed the candidates."""
    far = 0.0
    for r in train:
        for xy, q in zip(r["candidate_xy"], r["candidate_success"]):
            if q is not None and q >= w - 1e-6:  # q is k/10 stored as float32 (0.7 -> 0.6999999)
                far = max(far, float(np.linalg.norm(np.asarray(xy) - goal_xy)))
    return far


def row(rows: list[dict], w: float, goal_xy: np.ndarray) -> dict:
    """The table's fields of one run."""
    train = [r for r in rows if r.get("kind") == "train"]
    evals = [r["success_rate"] for r in rows if r.get("kind") == "eval"]
    best = max(train, key=lambda r: r["train_success"])
    c = cost(rows, w)
    return {
        "env_steps": c["env_steps"], "updates": c["updates"],
        "candidate_eval": c["share_candidate_eval"], "post_eval": c["share_post_eval"],
        "stage": max(r["stage"] for r in train), "base_length": train[-1]["base_length"],
        "mastered_cm": 100 * farthest_mastered(train, goal_xy, w),
        "queries": train[-1]["n_queried"], "eval_last": evals[-1], "eval_best": max(evals),
        "train_best": best["train_success"], "train_best_at": best["env_steps"],
    }


def markdown(name: str, r: dict) -> str:
    return (f"| {name} | {r['env_steps']:,.0f} | {r['updates']:,} | {r['candidate_eval']:.0%} / {r['post_eval']:.0%} | "
            f"{r['stage']} of {r['base_length']} | {r['mastered_cm']:.1f} | {r['queries']} | "
            f"{r['eval_last']:.2f}, {r['eval_best']:.2f} | "
            f"{r['train_best']:.2f} ({r['train_best_at']:,}) |")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m clfd_jax.analysis.run_table", description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=pathlib.Path, help="run folders (each with a metrics.jsonl)")
    p.add_argument("--budget", type=float, default=None, help="read each run up to this many env steps")
    p.add_argument("--w", type=float, default=0.7, help="the runs' score threshold w")
    a = p.parse_args(argv)
    print(HEADER)
    print("|" + "---|" * HEADER.count(" | ") + "---|")
    for run in a.runs:
        rows = run_rows(run)
        task = yaml.safe_load((run / "config.yaml").read_text())["env"]["task"]
        try:
            print(markdown(run.name, row(within_budget(rows, a.budget), a.w, np.asarray(envs.spec(task).goal[:2]))))
        except (ValueError, KeyError) as e:
            raise SystemExit(f"error: {run}: not a clfd run's metrics ({e})")


if __name__ == "__main__":
    main()
