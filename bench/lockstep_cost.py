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

It also prices the two cures considered (``--phase-cost``: what one iteration's non-update work,
its roll-outs, costs in update trips), against the same runs' current cost (trips plus one
phase per round):

- ``per_run_evaluations``: evaluation points as per-run events, so rounds synchronise only at
  segment ends (``--segment-points``) and not at every evaluation point;
- ``update_debt`` (``--block``): every round is one phase, masked for the runs still paying
  updates, then a block of B update trips in which each run pays its own update debt.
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
    point every run reached: it synchronises at every evaluation point."""
    trips, rounds, done = schedule(runs, eval_every, segment_points=1, phase_cost=0)
    mean_iterations = sum(done) / len(runs)
    mean_updates = _mean_updates(runs, done)
    return {
        "runs": len(runs), "env_steps_replayed": _horizon(runs, eval_every), "eval_every": eval_every,
        "rounds": rounds, "mean_iterations_per_run": round(mean_iterations, 2),
        "round_overhead": round(rounds / mean_iterations, 3),
        "update_loop_trips": trips, "mean_updates_per_run": round(mean_updates, 1),
        "update_overhead": round(trips / mean_updates, 3),
    }


def _horizon(runs, eval_every: int) -> int:
    return min(r[-1][0] for r in runs) // eval_every * eval_every


def _mean_updates(runs, done) -> float:
    return sum(sum(u for _, u in r[:k]) for r, k in zip(runs, done)) / len(runs)


def schedule(runs: list[list[tuple[int, int]]], eval_every: int, segment_points: int,
             phase_cost: int) -> tuple[int, int, list[int]]:
    """(cost, rounds, iterations each run made) when the runs synchronise every ``segment_points``
    evaluation points (1: today's sweep); cost = update trips + ``phase_cost`` per round."""
    n = len(runs)
    done, steps, cost, rounds = [0] * n, [0] * n, 0, 0
    points = list(range(eval_every, _horizon(runs, eval_every) + 1, eval_every))
    for first in range(0, len(points), segment_points):
        end = points[min(first + segment_points, len(points)) - 1]
        while any(s < end for s in steps):
            active = [i for i in range(n) if steps[i] < end]
            cost += phase_cost + max(runs[i][done[i]][1] for i in active)
            rounds += 1
            for i in active:
                steps[i] = runs[i][done[i]][0]
                done[i] += 1
    return cost, rounds, done


def update_debt(runs: list[list[tuple[int, int]]], done: list[int], block: int, phase_cost: int) -> int:
    """Cost of the first ``done[i]`` iterations of every run when each round is one phase (for
    the runs whose debt is paid: their next iteration's roll-outs add its updates as debt) and
    then ``block`` update trips."""
    n = len(runs)
    k, debt, finished, cost = [0] * n, [0] * n, [False] * n, 0
    while True:
        waiting = [i for i in range(n) if not finished[i] and debt[i] == 0]
        if waiting:
            cost += phase_cost
            for i in waiting:
                if k[i] == done[i]:
                    finished[i] = True
                else:
                    debt[i], k[i] = runs[i][k[i]][1], k[i] + 1
        if all(finished):
            return cost
        cost += block
        debt = [max(0, d - block) for d in debt]


def cures(runs, eval_every: int, segment_points: int, phase_cost: int, blocks: list[int]) -> dict:
    """Both cures against the current schedule, as cost / the mean run's updates."""
    now, _, now_done = schedule(runs, eval_every, 1, phase_cost)
    mean = _mean_updates(runs, now_done)
    events, _, done = schedule(runs, eval_every, segment_points, phase_cost)
    assert done == now_done, "both schedules make every run's same iterations"
    return {
        "phase_cost_in_update_trips": phase_cost, "segment_points": segment_points,
        "current": round(now / mean, 3), "per_run_evaluations": round(events / mean, 3),
        "update_debt": {str(b): round(update_debt(runs, done, b, phase_cost) / mean, 3) for b in blocks},
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("metrics", nargs="+", type=pathlib.Path, help="metrics.jsonl of runs of one config, one per seed")
    p.add_argument("--eval-every", type=int, default=1000, help="run.eval_every of the runs (env steps)")
    p.add_argument("--phase-cost", type=int, nargs="+", default=[100, 300],
                   help="what an iteration's roll-outs cost, in update trips (the cures' estimates)")
    p.add_argument("--segment-points", type=int, default=6, help="evaluation points per sweep segment")
    p.add_argument("--block", type=int, nargs="+", default=[64, 128, 256, 512, 1024], help="update_debt's B")
    p.add_argument("--out", type=pathlib.Path, required=True)
    args = p.parse_args()
    runs = [iterations(m) for m in args.metrics]
    if any(not r for r in runs):
        raise SystemExit("a metrics file has no train rows: " + ", ".join(str(m) for m, r in zip(args.metrics, runs) if not r))
    result = {"metrics": [str(m) for m in args.metrics], **lockstep(runs, args.eval_every),
              "cures": [cures(runs, args.eval_every, args.segment_points, c, args.block) for c in args.phase_cost]}
    print(json.dumps(result, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
