"""Where a clfd run's env steps go: training, demos, and candidate evaluation by candidate level.

    python -m clfd_jax.analysis.eval_cost RUN_DIR [RUN_DIR ...] [--w 0.7] [--json]

Reads a run's ``metrics.jsonl`` (its iteration rows). Each iteration's candidate-evaluation
steps are regressed, without intercept, on the counts of active candidates at q = 0, 0 < q < w
and q >= w (least squares, ``numpy.linalg.lstsq``): each coefficient is what one candidate of
that level costs an iteration, so each level's share of the evaluation steps is its coefficient
times its summed count over the total. This tells what fills the evaluation budget: candidates
the learner has not reached (q = 0) or ones it has mastered (q >= w).
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

LEVELS = ("q=0", "0<q<w", "q>=w")


def level_counts(row: dict, w: float) -> np.ndarray:
    """Active candidates of an iteration row at each level (``candidate_success``: NaN/None inactive)."""
    q = np.array([np.nan if v is None else v for v in row["candidate_success"]], float)
    q = q[np.isfinite(q)]
    return np.array([np.sum(q == 0), np.sum((q > 0) & (q < w)), np.sum(q >= w)], float)


def cost(rows: list[dict], w: float) -> dict:
    """Shares of the run's env steps (training, candidate evaluation by level, post-update
    evaluation) and the per-candidate cost of each level, from its iteration rows."""
    train = [r for r in rows if r.get("kind") == "train" and "candidate_success" in r]
    if not train:
        raise ValueError("no clfd iteration rows (kind 'train' with candidate_success)")
    counts = np.stack([level_counts(r, w) for r in train])
    eval_steps = np.array([r["eval_steps"] for r in train], float)
    coef, *_ = np.linalg.lstsq(counts, eval_steps, rcond=None)
    by_level = coef * counts.sum(axis=0)
    total_eval = eval_steps.sum()
    env_steps = float(train[-1]["env_steps"])
    post = float(sum(r["post_steps"] for r in train))
    return {
        "iterations": len(train), "env_steps": env_steps,
        "updates": int(sum(r.get("updates", 0) for r in train)),
        "share_candidate_eval": round(total_eval / env_steps, 3), "share_post_eval": round(post / env_steps, 3),
        "share_training": round(sum(r["train_steps"] for r in train) / env_steps, 3),
        "steps_per_candidate": {lv: round(float(c), 1) for lv, c in zip(LEVELS, coef)},
        "share_of_candidate_eval": {lv: round(float(b / total_eval), 3) for lv, b in zip(LEVELS, by_level)},
        "mean_candidates": {lv: round(float(c), 2) for lv, c in zip(LEVELS, counts.mean(axis=0))},
    }


def run_rows(run: pathlib.Path) -> list[dict]:
    """The rows of a run folder's ``metrics.jsonl``, for the command lines (an exit naming it if absent)."""
    log = run / "metrics.jsonl"
    if not log.exists():
        raise SystemExit(f"error: {log} does not exist; give run folders written by train.py")
    return [json.loads(line) for line in log.read_text().splitlines() if line.strip()]


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m clfd_jax.analysis.eval_cost", description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=pathlib.Path, help="run folders (each with a metrics.jsonl)")
    p.add_argument("--w", type=float, default=0.7, help="the runs' score threshold w")
    p.add_argument("--json", action="store_true", help="one JSON object per run instead of a table row")
    a = p.parse_args(argv)
    if not a.json:
        print("| run | env steps | updates | candidate eval | post-update eval | training "
              "| q = 0 | 0 < q < w | q >= w |")
        print("|---|---|---|---|---|---|---|---|---|")
    for run in a.runs:
        rows = run_rows(run)
        try:
            c = cost(rows, a.w)
        except ValueError as e:
            raise SystemExit(f"error: {run}: {e}")
        if a.json:
            print(json.dumps({"run": str(run), **c}))
            continue
        s = c["share_of_candidate_eval"]
        print(f"| {run.name} | {c['env_steps']:,.0f} | {c['updates']:,} | {c['share_candidate_eval']:.0%} | "
              f"{c['share_post_eval']:.0%} | {c['share_training']:.0%} | "
              f"{s['q=0']:.0%} | {s['0<q<w']:.0%} | {s['q>=w']:.0%} |")


if __name__ == "__main__":
    main()
