"""The comparison command: every method on one task for N seeds, one figure and one table.

    python -m clfd_jax.compare --task reach_v0 --seeds 3 [--methods clfd,awac] [--protocol shared]
                               [section.key=value ...]

Runs the paper's setting of the task and each method (``config.paper_setting``) under ``--protocol``
(``method.protocol``; default ``paper``: each baseline on its own paper's learner) + the overrides,
applied to every method alike, for seeds 0..N-1 with ``clfd_jax.running.curves.run_seeds`` and
writes, under ``--out`` (default ``runs/compare/<protocol>/<task>``): ``<method>.json`` (the
learning-curve record, rewritten after every seed), ``comparison.png`` (mean success vs env steps,
min-max band over seeds, one line per method, like the paper's Fig. 3) and ``table.md`` (final
success, convergence step, first step at 95 %). Seeds already recorded are not rerun and an
interrupted run resumes from its checkpoint, so rerunning the same command continues an interrupted
comparison. clfd's config is the same under both protocols: its record of the same runs under the
other protocol is tabled, not run again (``running.other_protocol``).
"""

from __future__ import annotations

import argparse
import pathlib

from clfd_jax import config
from clfd_jax.analysis import report
from clfd_jax.config import PROTOCOLS
from clfd_jax.running import cli, compile_cache, other_protocol
from clfd_jax.running.cli import HelpFormatter, add_comparison_arguments, run_main
from clfd_jax.running.curves import run_seeds
from envs import tasks


def main(argv=None) -> str:
    p = argparse.ArgumentParser(prog="python -m clfd_jax.compare", description=__doc__.split("\n\n", 2)[0] + "\n\n"
                                + __doc__.split("\n\n", 2)[1], formatter_class=HelpFormatter)
    p.add_argument("--task", required=True, choices=list(tasks.TASKS), help="short task name")
    p.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 for every method")
    p.add_argument("--methods", default=",".join(config.METHODS), help="comma-separated methods")
    add_comparison_arguments(
        p, PROTOCOLS,
        out_help="folder for the records, runs, figure and table (default: runs/compare/<protocol>/<task>)",
        progress_help="no progress bars (e.g. for logs)",
        overrides_help="config overrides for every method and seed, e.g. run.total_env_steps=40000")
    a = p.parse_args(argv)
    compile_cache.enable()
    methods = cli.names(a.methods, config.METHODS, "methods")
    out = pathlib.Path(a.out or f"runs/compare/{a.protocol}/{a.task}")
    seeds = list(range(a.seeds))
    records = {}
    for method in methods:
        overrides = [*config.paper_setting(a.task, method), f"method.protocol={a.protocol}", *a.overrides,
                     f"run.out_dir={out / 'runs' / method}"]
        elsewhere = other_protocol.record(out, method, a.protocol, overrides, seeds)
        if elsewhere is not None:
            print(f"{method}: the record {elsewhere} (its config is the same under every protocol)")
        else:
            run_seeds(None, seeds, overrides, out / f"{method}.json", progress=not a.no_progress)
        records[method] = elsewhere or out / f"{method}.json"
    title = f"{tasks.TASKS[a.task].env}, {a.seeds} seeds, protocol {a.protocol}"
    table = report.main([f"{m}={records[m]}" for m in methods] + ["--out", str(out / "comparison.png"),
                                                                  "--title", title])
    (out / "table.md").write_text(f"Protocol: {a.protocol}.\n\n{table}\n")
    return table


if __name__ == "__main__":
    run_main(main)
