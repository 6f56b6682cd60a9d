"""How does a sweep's cost grow with its number of runs: ms per vmapped env step for R runs, and a trace.

    python -m bench sweep_scaling [--task reach_v0 --method awac] [--runs 1,10,40] [--trace 10] \
        [section.key=value ...]

If the cost per step barely grows with R, the device is waiting on launches and host round-trips,
not computing: more runs per program are then nearly free, and fewer kernels or loop trips per
step are what speeds a run up.
"""

from __future__ import annotations

import collections
import gzip
import json
import pathlib

import jax
import numpy as np

from bench import common
from clfd_jax.core.grid import Grid
from clfd_jax.running.sweep import Sweep


def busy_seconds(intervals: list[tuple[float, float]]) -> float:
    """Length of the union of [start, end) intervals (microseconds in, seconds out)."""
    total, end = 0.0, -np.inf
    for s, e in sorted(intervals):
        if s > end:
            total += e - s
            end = e
        elif e > end:
            total += e - end
            end = e
    return total * 1e-6


def summarise_trace(trace_dir: pathlib.Path, wall_s: float, env_steps: int) -> dict:
    """Device kernel time from the newest Perfetto trace under ``trace_dir``, without TensorBoard:
    the device's busy time (the union of its kernels' intervals) over the wall time, the kernel
    count per env step, and the kernels that take the most time.

    A device's process holds a thread per stream ("Stream #N...") and derived lines ("XLA Ops",
    "XLA Modules", ...) that repeat or span the kernels; busy time and kernel statistics come
    from the stream threads, and every thread's own busy time is listed too."""
    files = sorted(trace_dir.rglob("*.trace.json.gz"), key=lambda f: f.stat().st_mtime)
    if not files:
        return {"error": f"no *.trace.json.gz under {trace_dir}"}
    events = json.loads(gzip.open(files[-1]).read())
    events = events.get("traceEvents", events)
    meta = [e for e in events if e.get("ph") == "M"]
    procs = {e["pid"]: e.get("args", {}).get("name", "") for e in meta if e.get("name") == "process_name"}
    threads = {(e["pid"], e.get("tid")): e.get("args", {}).get("name", "") for e in meta
               if e.get("name") == "thread_name"}
    device_pids = {pid for pid, n in procs.items() if "/device:" in n and "/device:CPU" not in n}
    spans = collections.defaultdict(list)
    for e in events:
        if e.get("ph") == "X" and e.get("pid") in device_pids:
            spans[(e["pid"], e.get("tid"))].append(e)
    if not spans:
        return {"error": "no device events in the trace", "processes": sorted(set(procs.values()))}
    per_thread = [{"process": procs[k[0]], "thread": threads.get(k, str(k[1])), "events": len(v),
                   "busy_s": round(busy_seconds([(e["ts"], e["ts"] + e.get("dur", 0.0)) for e in v]), 4)}
                  for k, v in spans.items()]
    streams = [k for k in spans if "stream" in threads.get(k, "").lower()] or list(spans)
    kernels = [e for k in streams for e in spans[k]]
    per_name, count = collections.Counter(), collections.Counter()
    for e in kernels:
        per_name[e["name"]] += e.get("dur", 0.0)
        count[e["name"]] += 1
    busy = busy_seconds([(e["ts"], e["ts"] + e.get("dur", 0.0)) for e in kernels])
    top = [{"name": n[:80], "total_ms": round(t * 1e-3, 2), "calls": count[n], "mean_us": round(t / count[n], 2)}
           for n, t in per_name.most_common(15)]
    return {"trace_file": str(files[-1]), "wall_s": round(wall_s, 3), "device_busy_s": round(busy, 4),
            "device_busy_fraction": round(busy / wall_s, 3), "kernels": len(kernels),
            "kernels_per_env_step": round(len(kernels) / max(env_steps, 1), 1),
            "mean_kernel_us": round(sum(per_name.values()) / len(kernels), 2), "top_kernels": top,
            "threads": per_thread}


def profile(config: str | None, runs: int, segments: int, overrides: tuple[str, ...], trace_dir: pathlib.Path | None,
            warmup: int = 1) -> dict:
    """One sweep over ``runs`` seeds (``Sweep``, the program ``python -m clfd_jax.reproduce`` runs),
    compiled, its first ``warmup`` segments run untimed (from the initial state), the next
    ``segments`` timed (one evaluation point, 1,000 env steps, each): compile s, ms per env step
    of the vmapped program (all runs step together), env steps/s per run and in aggregate. With
    ``trace_dir``, one more segment is traced with ``jax.profiler`` and summarised
    (``summarise_trace``); the trace itself stays there."""
    grid = Grid(name=f"profile_{runs}", config=config, overrides=overrides,
                axes=(("run.seed", tuple(range(runs))),))
    sweep = Sweep(grid, n_devices=1, segment_points=1)
    if sweep.n_segments < warmup + segments:
        raise SystemExit(f"run.total_env_steps / run.eval_every gives {sweep.n_segments} segments; "
                         f"need {warmup + segments}")
    plan = sweep.plan()
    state, hp = sweep.batch_inputs(sweep.batch_indices(plan["batch"], 0))
    for s in range(warmup):  # from the initial state, untimed (many: to time the converged regime)
        state, rows = sweep.run_segment(state, hp, s)
    steps0 = np.asarray(jax.device_get(rows["env_steps"]))[:, -1]

    def timed_segments(state):
        for s in range(warmup, warmup + segments):
            state, rows = sweep.run_segment(state, hp, s)
        return state, rows

    t, (state, rows) = common.timed(timed_segments, state, repeats=0)
    wall = t["first_s"]
    steps = np.asarray(jax.device_get(rows["env_steps"]))[:, -1]
    per_run = float(np.mean(steps - steps0))  # env steps each run advanced while timed
    if per_run == 0:
        raise SystemExit(f"the {segments} timed segment(s) advanced no env steps (one iteration spans them): "
                         "raise --segments")
    out = {"runs": runs, "compile_s": plan["compile_s"], "warmup_points": warmup,
           "success_rate_at_end": round(float(np.mean(np.asarray(jax.device_get(rows["success_rate"]))[:, -1])), 3),
           "timed_s": round(wall, 3), "env_steps_per_run": per_run,
           "ms_per_vmapped_env_step": round(1e3 * wall / per_run, 3),
           "env_steps_per_s_per_run": round(per_run / wall, 1),
           "env_steps_per_s_total": round(runs * per_run / wall, 1)}
    if trace_dir is not None:
        s = warmup + segments
        if s >= sweep.n_segments:
            raise SystemExit("--trace needs one segment more than --warmup-points + --segments")
        with jax.profiler.trace(str(trace_dir), create_perfetto_trace=True):
            t, (state, rows) = common.timed(sweep.run_segment, state, hp, s, repeats=0)
        wall = t["first_s"]
        advanced = int(np.mean(np.asarray(jax.device_get(rows["env_steps"]))[:, -1] - steps))
        out["trace"] = summarise_trace(trace_dir, wall, advanced)
    return out


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    common.add_setting(p, "awac")
    p.add_argument("--runs", default="1,10,40", help="comma-separated run counts")
    p.add_argument("--segments", type=int, default=2, help="timed segments of 1,000 env steps")
    p.add_argument("--warmup-points", type=int, default=1,
                   help="untimed segments first (15 on ReachWithObstacleV0: the converged regime, short episodes)")
    p.add_argument("--trace", type=int, default=None, help="also trace one segment of the sweep of this many runs")
    p.add_argument("--trace-dir", type=pathlib.Path, default=pathlib.Path("runs/bench/sweep_scaling_trace"))
    p.add_argument("overrides", nargs="*")
    a = p.parse_args(argv)
    if a.quick:
        a.runs, a.segments, a.overrides = "1,2", 1, [*common.TINY_LEARNER, *a.overrides]
    overrides = (f"run.total_env_steps={1000 * (a.warmup_points + a.segments + 2)}", "run.eval_every=1000",
                 *common.setting(a))
    rec = common.Record(__name__, argv, {"config": a.config, "overrides": list(overrides), "runs": a.runs,
                                         "segments": a.segments, "warmup_points": a.warmup_points}, a.out)
    rows = []
    for runs in (int(r) for r in a.runs.split(",")):
        rows.append(profile(a.config, runs, a.segments, overrides, a.trace_dir if runs == a.trace else None,
                            a.warmup_points))
        print(json.dumps(rows[-1]), flush=True)
        rec.save(rows)
    return rec.data
