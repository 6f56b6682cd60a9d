"""What running seeds in lockstep costs a vmapped sweep, from the iteration rows of ``train.py`` runs.

    python bench/lockstep_cost.py --out bench/results/lockstep_cost_clfd.json \
        bench/results/clfd_reach_v0_paper_cpu_seeds/*_metrics.jsonl

A sweep point equals the ``train.py`` run of its config, but its runs advance together: the
sweep's segment is a ``lax.while_loop`` of iterations up to the next evaluation point, vmapped
over runs, so every round of it lasts as long as its slowest run's iteration, and inside an
iteration the update loop (``lax.fori_loop`` over as many updates as the iteration's env steps)
runs the largest count of any run. Runs that need fewer updates, or have already reached the
point, are masked but wait. On a device that is not compute-bound (a GPU at these sizes, where a
sweep step costs its launches), time goes with those loop trips, not with the work of the mean
run. This replays the runs' recorded iterations (``updates`` and ``env_steps`` of each train
row) through that schedule and reports the update-loop trips against the mean run's updates,
and the rounds against the mean run's iterations. It is a lower bound: masked runs are counted
as not looping, where under ``vmap`` their speculative iteration's count also enters the max.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from clfd_jax import metrics_log  # noqa: E402


def iterations(path: pathlib.Path) -> list[tuple[int, int]]:
    """(env steps after the iteration, updates in it) for each train row of a metrics.jsonl."""
    return [(int(r["env_steps"]), int(r["updates"])) for r in metrics_log.read(path, "train")]


def lockstep(runs: list[list[tuple[int, int]]], eval_every: int) -> dict:
    """The whole-run schedule of ``clfd_jax.whole_run`` over ``runs``, up to the last evaluation
    point every run reached."""
    horizon = min(r[-1][0] for r in runs) // eval_every * eval_every
    n = len(runs)
    done, steps = [0] * n, [0] * n
    rounds = trips = 0
    for point in range(eval_every, horizon + 1, eval_every):
        while any(s < point for s in steps):
            active = [i for i in range(n) if steps[i] < point]
            trips += max(runs[i][done[i]][1] for i in active)
            rounds += 1
            for i in active:
                steps[i] = runs[i][done[i]][0]
                done[i] += 1
    mean_iterations = sum(done) / n
    mean_updates = sum(sum(u for _, u in r[:k]) for r, k in zip(runs, done)) / n
    return {
        "runs": n, "env_steps_replayed": horizon, "eval_every": eval_every,
        "rounds": rounds, "mean_iterations_per_run": round(mean_iterations, 2),
        "round_overhead": round(rounds / mean_iterations, 3),
        "update_loop_trips": trips, "mean_updates_per_run": round(mean_updates, 1),
        "update_overhead": round(trips / mean_updates, 3),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("metrics", nargs="+", type=pathlib.Path, help="metrics.jsonl of runs of one config, one per seed")
    p.add_argument("--eval-every", type=int, default=1000, help="run.eval_every of the runs (env steps)")
    p.add_argument("--out", type=pathlib.Path, required=True)
    args = p.parse_args()
    runs = [iterations(m) for m in args.metrics]
    if any(not r for r in runs):
        raise SystemExit("a metrics file has no train rows: " + ", ".join(str(m) for m, r in zip(args.metrics, runs) if not r))
    result = {"metrics": [str(m) for m in args.metrics], **lockstep(runs, args.eval_every)}
    print(json.dumps(result, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
