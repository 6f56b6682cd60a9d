"""How long does one run take, and what does compiling cost: ``train.py`` from process start to exit, cold and warm.

    python -m bench train_run [--task reach_v0 --method clfd] [--steps 20000] [section.key=value ...]

Runs ``python train.py --task T --method M run.total_env_steps=N --no-progress [overrides]`` twice, each
in a fresh process, with one new, empty JAX compilation cache folder: ``cold`` (every program
compiled) and then ``warm`` (the programs loaded from that cache). Per run: the process wall
time; the wall time (the run's own clock, ``wall_s`` of its evaluation rows) of its first
evaluation (imports, env, demo pool, the evaluation program), of its second (the first iteration
done, so its program compiled) and of its last; training env steps/s between the second and the
last evaluation; and, from JAX's compile log (``JAX_LOG_COMPILES=1``), the seconds of XLA
compilation, lowering to MLIR and tracing, in all and per program for those over 1 s.
``same_metrics`` says whether both runs wrote the same metric rows (wall times aside), as a
rerun must.
"""

from __future__ import annotations

import collections
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench import common

QUICK = (*common.TINY_LEARNER, "run.eval_every=100")
# JAX's compile log lines (jax._src.dispatch.log_elapsed_time)
PHASES = {"xla_compile": re.compile(r"Finished XLA compilation of (.+?) in ([\d.]+) sec"),
          "lowering": re.compile(r"Finished jaxpr to MLIR module conversion (.+?) in ([\d.]+) sec"),
          "tracing": re.compile(r"Finished tracing(?: \+ transforming)? (.+?) for \w+ in ([\d.]+) sec")}


def compile_log(stderr: str) -> dict:
    """Seconds per phase in all, the number of programs compiled, and the programs over 1 s."""
    out = {}
    for phase, pattern in PHASES.items():
        per = collections.defaultdict(float)
        count = 0
        for name, seconds in pattern.findall(stderr):
            per[name] += float(seconds)
            count += 1
        out[phase] = {"total_s": round(sum(per.values()), 1), "count": count,
                      "over_1s": {n: round(s, 1) for n, s in sorted(per.items(), key=lambda x: -x[1]) if s > 1}}
    return out


def one_run(command: list[str], env: dict, out_dir: Path) -> dict:
    t = time.perf_counter()
    proc = subprocess.run([*command, f"run.out_dir={out_dir}"], env=env, cwd=common.ROOT, capture_output=True,
                          text=True)
    wall = time.perf_counter() - t
    if proc.returncode:
        raise SystemExit(f"train.py exited with {proc.returncode}:\n{proc.stderr[-4000:]}")
    (metrics,) = out_dir.glob("*/metrics.jsonl")
    rows = [json.loads(line) for line in metrics.read_text().splitlines()]
    evals = [r for r in rows if r["kind"] == "eval"]
    first, second, last = evals[0], evals[min(1, len(evals) - 1)], evals[-1]
    span = last["wall_s"] - second["wall_s"]
    return {
        "process_wall_s": round(wall, 1),
        "first_eval_s": round(first["wall_s"], 1), "second_eval_s": round(second["wall_s"], 1),
        "last_eval_s": round(last["wall_s"], 1), "env_steps": last["env_steps"],
        "train_env_steps_per_s": round((last["env_steps"] - second["env_steps"]) / span, 1) if span > 0 else None,
        "final_success": last["success_rate"],
        "compile_log": compile_log(proc.stderr),
        "rows": [{k: v for k, v in r.items() if k != "wall_s"} for r in rows],
    }


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    common.add_setting(p, "clfd")
    p.add_argument("--steps", type=int, default=20_000, help="run.total_env_steps of each run")
    p.add_argument("overrides", nargs="*")
    a = p.parse_args(argv)
    if a.quick:
        a.method, a.steps, a.overrides = "awac", 300, [*QUICK, *a.overrides]
    command = [sys.executable, "train.py", *(["--config", a.config] if a.config else []), "--task", a.task,
               "--method", a.method, f"run.total_env_steps={a.steps}", "--no-progress", *a.overrides]
    rec = common.Record(__name__, argv, {"config": a.config, "task": a.task, "method": a.method, "steps": a.steps,
                                         "overrides": a.overrides,
                                         "command": " ".join(["python", *command[1:]])}, a.out)
    results = {}
    with tempfile.TemporaryDirectory(prefix="bench_train_run_") as tmp:
        env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": f"{tmp}/jax_cache", "JAX_LOG_COMPILES": "1"}
        env.pop("CLFD_JAX_NO_COMPILE_CACHE", None)
        for name in ("cold", "warm"):
            results[name] = one_run(command, env, Path(tmp) / name)
            print(name, {k: v for k, v in results[name].items() if k not in ("rows", "compile_log")},
                  {k: v["total_s"] for k, v in results[name]["compile_log"].items()}, flush=True)
            rec.save(results)
    results["same_metrics"] = results["cold"].pop("rows") == results["warm"].pop("rows")
    return rec.save(results)
