"""The paper's simulation comparison: 4 tasks x 4 methods x N seeds, as one sweep per (task, method).

    python -m clfd_jax.reproduce                                   # everything, 10 seeds, protocol paper
    python -m clfd_jax.reproduce --protocol shared                 # the shared-learner ablation
    python -m clfd_jax.reproduce --tasks reach_v0 --seeds 5 --docs docs/reproduction
    python -m clfd_jax.reproduce --budget push_v1=300000 --budget-axis training learner.batch_size=512
    python -m clfd_jax.reproduce --report-only --out runs/reproduce/paper --docs docs/reproduction/paper

Each (task, method) is ``train.py sweep`` over ``run.seed`` with
the paper's setting ``--task <task> --method <method>`` under ``--protocol`` (``method.protocol``: ``paper``, each
baseline on its own paper's learner, or ``shared``, every method on clfd's) and the task's
env-step budget (``envs.tasks``), so its seeds run as one vmapped program. ``--budget-axis
training`` counts clfd's budget in training and demo steps only
(``curriculum.count_eval_steps=false``); the baselines simulate no other steps, so for them both
axes are one. Rerunning the command continues: a finished sweep (its ``summary.json``) is kept,
an interrupted one resumes from its checkpoint; ``--report-only`` runs nothing and tables the
finished sweeps (the others as "not run yet"), for a comparison run in several sittings. clfd's
config is the same under both protocols, so its finished sweep under the other protocol is used,
not run again (``running.other_protocol``). On a GPU the next sweeps' programs compile in threads while
one runs (``--compile-ahead``), so most of the 16 compilations are hidden behind device work;
with ``--jobs N`` the sweeps run in N worker processes at once (each this command for one (task,
method), its log in ``<out>/logs/``): for CPU cores left idle by one sweep. On one GPU it does
not pay: the processes take turns on the card (7 at once made each sweep 7.4x slower on an
H100). Outputs, under ``--docs``: ``reproduction.png`` (one panel per task, success vs env steps
per method, mean and min-max over seeds), ``reproduction.md`` (final success, convergence step,
next to the paper's numbers; the paper's claims, each with its verdict (reproduced, not
reproduced, undecidable here, not yet run) and its reason, and each sweep's time and cost:
``clfd_jax.claims``) and ``<task>_<method>.json`` (the raw per-seed curves and
summaries, in ``clfd_jax.running.curves``' record format, which ``clfd_jax.analysis.report``
reads).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import jax
import numpy as np
import yaml
from tqdm.auto import tqdm

from clfd_jax import claims, config
from clfd_jax.analysis import plots, report, stats, sweep_report
from clfd_jax.analysis.stats import TRAINING_AXIS
from clfd_jax.config import PROTOCOLS, protocol_free
from clfd_jax.core.grid import Grid
from clfd_jax.running import cli, compile_cache, distributed, other_protocol, runner, sweep
from clfd_jax.running.cli import HelpFormatter, add_comparison_arguments, run_main
from clfd_jax.running.curves import first_reaching
from envs import tasks as task_records

BUDGET_AXES = ("all", "training")  # --budget-axis: what clfd's budget counts (curriculum.count_eval_steps)


def _on_axis(steps: list, success: list) -> dict:
    """A seed's curve on the x-axis ``steps`` and what the table reads from it there. From the
    curve, not a point's stored fields: a sweep finished under an older rule is read by today's."""
    return {"env_steps": steps[-1], "env_steps_curve": steps, "success_curve": success,
            "convergence_step": stats.convergence_step(steps, success),
            "first_step_at_0.95": first_reaching(steps, success, 0.95)}


def seed_record(points: list[dict], grid: Grid, extra: dict) -> dict:
    """A sweep's points as a learning-curve record (``clfd_jax.running.curves.run_seeds``' format)."""
    seeds = {}
    for p in points:
        seeds[str(p["run.seed"])] = {
            "final_success": p["final_success"], "best_success": p["best_success"],
            **_on_axis(p["env_steps_curve"], p["success_curve"]),
            "diverged_at_step": p.get("diverged_at_step"),
            "last_iteration": p["last_iteration"],
            **({"curriculum_eval_steps_curve": p["curriculum_eval_steps_curve"]}  # clfd's sweeps (CLfDState)
               if "curriculum_eval_steps_curve" in p else {}),
        }
    return {"config": grid.config, "overrides": list(grid.overrides), "seeds": seeds, **extra}


def training_axis(rec: dict) -> dict | None:
    """A clfd record re-read on an x-axis of training steps only: its curriculum-evaluation steps
    (candidate and post-update roll-outs, which bring no update) taken off each evaluation's env
    step. None for a record that did not log them (the other methods), and for one whose sweep
    counted none of them already (``curriculum.count_eval_steps=false``: its own axis is this one)."""
    if "curriculum.count_eval_steps=false" in rec.get("overrides", ()):
        return None
    if not all("curriculum_eval_steps_curve" in r for r in rec["seeds"].values()):
        return None
    seeds = {}
    for seed, r in rec["seeds"].items():
        steps = (np.asarray(r["env_steps_curve"]) - np.asarray(r["curriculum_eval_steps_curve"])).tolist()
        seeds[seed] = {**r, **_on_axis(steps, r["success_curve"])}
    return {**rec, "seeds": seeds}


def with_training_axis(records: dict) -> dict:
    """``records`` plus, after each clfd record that logged its evaluation steps, its ``training_axis``."""
    out = {}
    for (task, method), rec in records.items():
        out[(task, method)] = rec
        if method == "clfd" and (alt := training_axis(rec)) is not None:
            out[(task, TRAINING_AXIS)] = alt
    return out


def task_grid(task: str, method: str, seeds: list[int], budget: int, overrides: list[str], protocol: str = "paper",
              budget_axis: str = "all") -> Grid:
    """The seed sweep of one (task, method) under ``protocol``; ``budget_axis`` ``training``
    leaves clfd's curriculum-evaluation steps out of its budget and x-axis."""
    axis = ["curriculum.count_eval_steps=false"] if budget_axis == "training" and method == "clfd" else []
    return Grid(name=f"{task}_{method}", config=None,
                overrides=(*config.paper_setting(task, method), f"run.total_env_steps={budget}",
                           f"method.protocol={protocol}", *axis, *overrides),
                axes=(("run.seed", tuple(seeds)),))


def planned(grid: Grid, log) -> sweep.Sweep:
    """The grid's sweep with its program compiled (what ``--compile-ahead`` does in threads)."""
    s = sweep.Sweep(grid)
    s.plan(log=log)
    return s


def run_one(grid: Grid, out: pathlib.Path, progress: bool, prepared: sweep.Sweep | None = None) -> dict:
    """Runs (or continues, or just reads) one (task, method) sweep; returns its record, made from
    the grid the sweep ran (its ``sweep.yaml``), so a finished sweep is tabled as what it was."""
    folder = out / grid.name
    if (folder / "summary.json").is_file():
        summary = json.loads((folder / "summary.json").read_text())
    else:
        summary = sweep.run_sweep(grid, out, progress=progress, resume=runner.has_checkpoint(folder), prepared=prepared)
    extra = {"wall_s": summary["wall_s"], "plan": summary["plan"], "backend": summary.get("backend")}
    if (folder / "sweep.yaml").is_file():
        saved = yaml.safe_load((folder / "sweep.yaml").read_text())
        grid = Grid.from_dict(saved["grid"])
        # a sweep from before the key existed ran every method on the shared learner
        extra["protocol"] = saved["static_config"]["method"].get("protocol", "shared")
    return seed_record(sweep_report.read_points(folder), grid, extra)


def run_in_workers(jobs: list[tuple[str, str]], n_workers: int, argv_of, out: pathlib.Path, log) -> None:
    """Runs each (task, method) sweep as its own ``python -m clfd_jax.reproduce`` process, at most
    ``n_workers`` at once, longest budget first; on a GPU each gets an equal share of its memory.
    A worker that fails stops the rest (its log's tail says why); rerunning continues."""
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    # Each worker allocates as it needs, up to its share: 4 workers each preallocating 0.225 of an H100
    # run out of memory at start. The share is also what each worker's sweep plans for.
    env.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    env.setdefault("XLA_PYTHON_CLIENT_MEM_FRACTION", f"{0.9 / n_workers:.3f}")
    queue, running = list(jobs), {}
    try:
        while queue or running:
            while queue and len(running) < n_workers:
                job = queue.pop(0)
                path = logs / f"{job[0]}_{job[1]}.log"
                with path.open("w") as f:
                    running[job] = (subprocess.Popen([sys.executable, "-m", "clfd_jax.reproduce", *argv_of(job)],
                                                     stdout=f, stderr=subprocess.STDOUT, env=env), path)
                log(f"worker started: {job[0]} {job[1]} (log {path})")
            time.sleep(1.0)
            for job, (proc, path) in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[job]
                if proc.returncode != 0:
                    tail = "".join(path.read_text().splitlines(keepends=True)[-15:])
                    raise SystemExit(f"error: the {job[0]} {job[1]} sweep failed (exit {proc.returncode}); "
                                     f"the end of {path}:\n{tail}\nfix it and rerun the same command to continue")
                log(f"worker done: {job[0]} {job[1]}")
    finally:  # an interrupted parent leaves no orphan sweeps (they resume from their checkpoints)
        for proc, _ in running.values():
            proc.terminate()
        for proc, _ in running.values():
            proc.wait()


def record_protocol(rec: dict) -> str:
    """The protocol a record's sweep ran under: as its sweep recorded it, else as its overrides
    name it (``task_grid`` does), else ``shared`` (the learner of sweeps from before the key)."""
    named = [o.split("=", 1)[1] for o in rec.get("overrides", ()) if o.startswith("method.protocol=")]
    return rec.get("protocol") or (named[-1] if named else "shared")


def side_by_side(records: dict[tuple[str, str], dict], not_run: list[tuple[str, str]] = (),
                 protocol: str = "paper") -> str:
    """One row per (task, method), tasks and methods in their canonical order; convergence by the
    paper's rule (``stats.convergence_step``) and the first step at 95 % (``report.summary_cells``),
    the mean success at the task's ``CHECKPOINTS``; the sweeps in ``not_run`` (``--report-only``'s
    unfinished, under ``protocol``) as rows that say so."""
    lines = ["| task | method | protocol | seeds | final success (mean ± std) | converged | median convergence step "
             "| reached 95 % | median first step at 95 % | mean success at checkpoints | diverged | paper |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    order = {t: i for i, t in enumerate(task_records.TASKS)}, {m: i for i, m in enumerate(config.METHODS)}
    order[1][TRAINING_AXIS] = order[1]["clfd"] + 0.5  # (with_training_axis's rows, after clfd's)
    for task, method in sorted([*records, *not_run], key=lambda job: (order[0][job[0]], order[1][job[1]])):
        record = task_records.TASKS[task]
        if (task, method) not in records:
            lines.append(f"| {record.env} | {method} | {protocol} | not run yet | | | | | | | | "
                         f"{record.paper.get(method, '')} |")
            continue
        rec = records[(task, method)]
        checkpoints = record.checkpoints
        at = ", ".join(f"{'-' if np.isnan(v) else f'{v:.2f}'} ({s // 1000}k)"  # -: past a seed's last step
                       for v, s in zip(report.mean_success_at(rec, checkpoints), checkpoints))
        diverged = sum(r.get("diverged_at_step") is not None for r in rec["seeds"].values())
        paper = record.paper.get(method, "")
        same = protocol_free("clfd" if method == TRAINING_AXIS else method)  # (clfd's other axis: its runs)
        shown_as = " = ".join(PROTOCOLS) if same else record_protocol(rec)
        cells = [record.env, method, shown_as, *report.summary_cells(rec), at, str(diverged), paper]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def parser() -> argparse.ArgumentParser:
    """The command line, with the cluster flags of ``train.py sweep`` (``running.distributed``)."""
    p = argparse.ArgumentParser(prog="python -m clfd_jax.reproduce", formatter_class=HelpFormatter,
                                description="\n\n".join(__doc__.split("\n\n")[:2]))
    p.add_argument("--tasks", default=",".join(task_records.paper_tasks()), help="comma-separated short task names")
    p.add_argument("--methods", default=",".join(m for m in config.METHODS if m == "clfd" or m in claims.BASELINES),
                   help="comma-separated methods (default: clfd and the paper's baselines)")
    p.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 of every (task, method), one sweep each")
    add_comparison_arguments(
        p, PROTOCOLS, out_help="where the sweep folders go (default: runs/reproduce/<protocol>)",
        progress_help="no progress bars: a line per segment (e.g. for logs)",
        overrides_help="config overrides for every run, e.g. learner.batch_size=512")
    p.add_argument("--budget", action="append", default=[], metavar="TASK=STEPS",
                   help="env-step budget of a task, repeatable (defaults: "
                        f"{', '.join(f'{r.short}={r.budget}' for r in task_records.TASKS.values())})")
    p.add_argument("--budget-axis", choices=BUDGET_AXES, default="all",
                   help="all: clfd's budget counts every simulated step; training: its training and demo steps only")
    p.add_argument("--docs", default=None,
                   help="where the figure, table and raw JSON go (default: docs/reproduction/<protocol>)")
    p.add_argument("--compile-ahead", type=int, default=None, metavar="K",
                   help="compile the next K sweeps' programs in threads while one runs (default: 1 on a GPU, "
                        "where compiling is host work that would otherwise leave the device idle, and a sweep runs "
                        "longer than the next one compiles; 0 on CPU and in several processes)")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="run the sweeps in N worker processes at once (default %(default)s: one after another in "
                        "this one; more only pays on CPU cores left idle, not on one GPU)")
    p.add_argument("--report-only", action="store_true",
                   help="run nothing: the figure and table from the sweeps finished under --out, the others listed "
                        "as not run yet (e.g. after a sitting that finished some of them)")
    p.add_argument("--sweeps-only", action="store_true", help=argparse.SUPPRESS)  # a --jobs worker: no figure
    distributed.add_arguments(p)  # every sweep across several processes (hosts or GPUs), as `train.py sweep`
    return p


@dataclasses.dataclass
class Comparison:
    """What one invocation compares and where: the (task, method) sweeps, each one's folder (its
    own, or the other protocol's finished one), those to run and those ``--report-only`` lacks."""

    tasks: list[str]
    budgets: dict[str, int]
    out: pathlib.Path
    docs: pathlib.Path
    grids: dict[tuple[str, str], Grid]
    roots: dict[tuple[str, str], pathlib.Path]
    todo: list[tuple[str, str]]
    not_run: list[tuple[str, str]]
    primary: bool  # process 0 of several, or this one alone: it writes the docs


def main(argv=None) -> str:
    """Reads the command line, plans the sweeps, runs those not finished, writes the report; returns its table."""
    a = parser().parse_args(argv)
    compile_cache.enable()
    t0 = time.perf_counter()
    tasks, methods, budgets = read_arguments(a)
    primary = join(a)
    try:
        plan = plan_comparison(a, tasks, methods, budgets, primary)
        ran = list(plan.todo)  # the sweeps this invocation runs (the others were finished)
        records = run_sweeps(a, plan)
    except distributed.ProcessLost as e:
        print(f"error: {e}", file=sys.stderr)
        distributed.leave(distributed.EXIT_LOST)
    except distributed.DistributedError as e:
        raise SystemExit(f"error: {distributed.label()}{e}") from None
    if a.sweeps_only or not primary:
        return ""
    return write_report(a, plan, records, ran, time.perf_counter() - t0)


def read_arguments(a: argparse.Namespace) -> tuple[list[str], list[str], dict[str, int]]:
    """The tasks, methods and each task's budget the command line names, checked."""
    tasks, methods = cli.names(a.tasks, task_records.TASKS, "tasks"), cli.names(a.methods, config.METHODS, "methods")
    budgets = {t: record.budget for t, record in task_records.TASKS.items()}
    for item in a.budget:
        task, _, steps = item.partition("=")
        if task not in budgets or not steps.isdigit():
            raise SystemExit(f"error: --budget {item!r} must look like reach_v0=60000")
        budgets[task] = int(steps)
    if a.compile_ahead is not None and a.compile_ahead < 0:
        raise SystemExit(f"error: --compile-ahead must be >= 0, got {a.compile_ahead}")
    if a.jobs < 1:
        raise SystemExit(f"error: --jobs must be >= 1, got {a.jobs}")
    return tasks, methods, budgets


def join(a: argparse.Namespace) -> bool:
    """Joins the other processes when the command line asks for several (``running.distributed``,
    before JAX starts); returns whether this process writes the docs (process 0, or the only one)."""
    cluster = distributed.from_args(a)
    if cluster is None:
        return True
    if a.jobs > 1:
        raise SystemExit(f"error: --jobs {a.jobs} runs sweeps in worker processes of this host; in several processes "
                         "(--coordinator, --num-processes, --process-id, --distributed) every sweep spans all of them: "
                         "drop --jobs")
    if a.compile_ahead:
        raise SystemExit(f"error: --compile-ahead {a.compile_ahead}: in several processes the sweeps compile one "
                         "after another, in the same order on every process: drop --compile-ahead")
    try:
        distributed.initialize(cluster)
    except distributed.DistributedError as e:
        raise SystemExit(f"error: {e}") from None
    return distributed.is_primary()


def plan_comparison(a: argparse.Namespace, tasks: list[str], methods: list[str], budgets: dict[str, int],
                    primary: bool) -> Comparison:
    """Every (task, method) sweep, where it is (``other_protocol.sweep_root``) and which are to run."""
    out = pathlib.Path(a.out or f"runs/reproduce/{a.protocol}")
    docs = pathlib.Path(a.docs or f"docs/reproduction/{a.protocol}")
    if primary:
        docs.mkdir(parents=True, exist_ok=True)
    grids = {(t, m): task_grid(t, m, list(range(a.seeds)), budgets[t], a.overrides, a.protocol, a.budget_axis)
             for t in tasks for m in methods}
    roots = {job: other_protocol.sweep_root(out, g, job[1], a.protocol) for job, g in grids.items()}
    for job, root in roots.items():
        if root != out and primary:
            print(f"{job[0]} {job[1]}: the finished sweep under {root} (its config is the same under every protocol)")
    todo = [job for job, g in grids.items() if not (roots[job] / g.name / "summary.json").is_file()]
    not_run = todo if a.report_only else []
    if a.report_only:
        if len(todo) == len(grids):
            raise SystemExit(f"error: --report-only found no finished sweep under {out} "
                             "(a finished one holds summary.json)")
        grids = {job: g for job, g in grids.items() if job not in todo}
        todo = []
    return Comparison(tasks, budgets, out, docs, grids, roots, todo, not_run, primary)


def run_sweeps(a: argparse.Namespace, plan: Comparison) -> dict[tuple[str, str], dict]:
    """Runs the sweeps not finished yet (``--jobs N``: in worker processes; else here, the next
    ``--compile-ahead`` compiling in threads meanwhile) and returns every sweep's record."""
    log = print if a.no_progress else tqdm.write
    todo = plan.todo
    if a.jobs > 1 and todo:
        run_in_workers(sorted(todo, key=lambda job: -plan.budgets[job[0]]), a.jobs,
                       lambda job: worker_argv(a, plan, job),
                       plan.out, log)
        todo = []  # all finished: the loop below reads them
    # the workers ran the sweeps; this process starts no JAX backend before them: on a GPU it would
    # preallocate 75 % of the card's memory, and the workers would not fit
    ahead = 0 if a.jobs > 1 or distributed.from_args(a) else \
        a.compile_ahead if a.compile_ahead is not None else (1 if jax.default_backend() == "gpu" else 0)
    records, futures = {}, {}
    pool = ThreadPoolExecutor(max_workers=max(ahead, 1), thread_name_prefix="compile-ahead")
    try:
        for job, grid in plan.grids.items():
            if job in todo and ahead:  # this job and the next K: compiling (or compiled) while this one runs
                i = todo.index(job)
                for nxt in todo[i:i + ahead + 1]:
                    if nxt not in futures:  # (setdefault would submit, and so compile, a second time)
                        futures[nxt] = pool.submit(planned, plan.grids[nxt], log)
            prepared = futures.pop(job).result() if job in futures else None
            rec = run_one(grid, plan.roots[job], not a.no_progress, prepared)
            if rec.get("protocol", a.protocol) != a.protocol and not protocol_free(job[1]):  # never mixed silently
                raise SystemExit(f"error: the finished sweep {plan.out / grid.name} ran under protocol "
                                 f"{record_protocol(rec)!r}, not {a.protocol!r}; pass --protocol "
                                 f"{record_protocol(rec)} or another --out")
            records[job] = rec
            if plan.primary:
                (plan.docs / f"{job[0]}_{job[1]}.json").write_text(json.dumps(rec, indent=1))
    finally:  # an interrupted run does not wait for compilations it will not use
        pool.shutdown(wait=False, cancel_futures=True)
    return records


def worker_argv(a: argparse.Namespace, plan: Comparison, job: tuple[str, str]) -> list[str]:
    """The command line of the ``--jobs`` worker that runs one (task, method) sweep."""
    return ["--tasks", job[0], "--methods", job[1], "--seeds", str(a.seeds),
            "--budget", f"{job[0]}={plan.budgets[job[0]]}",
            "--protocol", a.protocol, "--budget-axis", a.budget_axis, "--out", str(plan.out), "--docs", str(plan.docs),
            "--compile-ahead", "0", "--sweeps-only", "--no-progress", *a.overrides]


def write_report(a: argparse.Namespace, plan: Comparison, records: dict, ran: list, wall_s: float) -> str:
    """``reproduction.png`` (a panel per task) and ``reproduction.md`` (the table, the claims, the
    costs); returns the table."""
    shown = with_training_axis(records)
    panels = {}
    for task in plan.tasks:
        mine = {m: rec for (t, m), rec in shown.items() if t == task}
        if not mine:  # (--report-only: none of this task's sweeps finished)
            continue
        end = max(max(r["env_steps"] for r in rec["seeds"].values()) for rec in mine.values())
        step_grid = np.linspace(0, end, 200)
        panels[f"{task_records.TASKS[task].env} (protocol {a.protocol})"] = {
            m: (step_grid, report.per_seed_curves(rec, step_grid)) for m, rec in mine.items()}
    plots.learning_curve_panels(panels, plan.docs / "reproduction.png")
    table = side_by_side(shown, plan.not_run, a.protocol)
    (plan.docs / "reproduction.md").write_text(
        f"Protocol: {a.protocol}; budget axis: {a.budget_axis}.\n\n{table}\n"
        f"{claims.claims_table(shown, a.budget_axis)}\n"
        f"{claims.cost_table(records)}\nThis invocation ran {len(ran)} of the {len(records)} sweeps (the others were "
        f"finished) in {wall_s:.0f} s on {jax.devices()[0].device_kind}.\n")
    print(table)
    return table


if __name__ == "__main__":
    run_main(main)
