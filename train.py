"""clfd-jax command line: one training run from a YAML config plus `section.key=value` overrides.

    python train.py                                        # quick clfd run on ReachWithObstacleV0 (~6 min, CPU)
    python train.py --task push_v1 --method awac run.seed=3 learner.utd=2   # the paper's setting, two knobs changed
    python train.py --config my.yaml --task push_v0        # a file of your own, on PushWithObstacleV0
    python train.py --resume runs/reach_v0_clfd_s0 [run.total_env_steps=100000]
    python train.py sweep --grid configs/sweeps/reach_v0_w_delta_g.yaml [--task reach_v1]
    python train.py --resume runs/reach_v0_w_delta_g        # continues an interrupted sweep
    python train.py eval runs/reach_v0_clfd_s0 --view runs/view/policy.html   # a trained policy

`--task` / `--method` give the paper's setting of a task and method (`configs/defaults.yaml` with
`env.task` and `method.name` set, `config.paper_setting`), over `--config` where one is given.
Writes runs/<run>/{config.yaml, metrics.jsonl, tb/, checkpoints/, learning_curve.png, summary.json}
and prints a summary line. `eval` loads a run's policy (clfd_jax.running.policy_io): its success on the
evaluation protocol's starts or on given ones, and its episodes as HTML/GIF. The oracle and demo
pool have their own CLI: `python -m envs.demo_pool`, `python -m envs.view`.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

QUICKSTART = "configs/quickstart.yaml"


def sweep_main(argv) -> int:
    """``train.py sweep``: every point of a grid as one compiled, vmapped program (clfd_jax.running.sweep)."""
    p = argparse.ArgumentParser(prog="train.py sweep", description=sweep_main.__doc__)
    p.add_argument("--grid", help="grid YAML (configs/sweeps/<name>.yaml)")
    p.add_argument("--resume", metavar="SWEEP_DIR", default=None,
                   help="continue the sweep in SWEEP_DIR as it was started (in several processes: every process)")
    p.add_argument("--config", default=None, help="run config (default: the grid file's `config:`)")
    add_setting_arguments(p)
    p.add_argument("overrides", nargs="*", help="section.key=value for every point, e.g. run.total_env_steps=40000")
    p.add_argument("--devices", type=int, default=None,
                   help="local devices to shard the runs over, per process (default: all; a resume: as started)")
    p.add_argument("--segment-points", type=int, default=None,
                   help="evaluation points per compiled call (progress and checkpoints in between; "
                        "default: 1/10 of the run)")
    p.add_argument("--max-batch", type=int, default=None, help="at most this many runs at once (default: what fits)")
    p.add_argument("--out-dir", default=None, help="root of the sweep folder (default: the config's run.out_dir)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (e.g. for logs)")
    from clfd_jax.running import distributed

    distributed.add_arguments(p)
    args = p.parse_intermixed_args(argv)
    if (args.grid is None) == (args.resume is None) or (args.resume and (args.overrides or _base_options(args))):
        p.error("give --grid (a new sweep, with --config, --task, --method and overrides if any) "
                "or --resume SWEEP_DIR (nothing else)")
    try:  # before JAX starts, and before the slow imports: a process that cannot join says so at once
        cluster = distributed.from_args(args)
        if cluster:
            distributed.initialize(cluster)
    except distributed.DistributedError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from clfd_jax.config import ConfigError, paper_setting
    from clfd_jax.core.grid import load_grid
    from clfd_jax.running import runner, sweep

    try:
        if args.resume:
            summary = sweep.resume_sweep(pathlib.Path(args.resume), not args.no_progress, args.devices)
        else:
            grid = load_grid(args.grid, args.config, (*paper_setting(args.task, args.method), *args.overrides))
            summary = sweep.run_sweep(grid, args.out_dir and pathlib.Path(args.out_dir), args.devices,
                                      args.segment_points, args.max_batch, progress=not args.no_progress)
    except distributed.ProcessLost as e:
        print(f"error: {e}", file=sys.stderr)
        distributed.leave(distributed.EXIT_LOST)
    except (sweep.GridError, ConfigError, runner.ResumeError, distributed.DistributedError) as e:
        print(f"error: {distributed.label()}{e}", file=sys.stderr)
        return 2
    print("summary: " + json.dumps({k: v for k, v in summary.items() if k != "table"}))
    print(summary["table"])
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    from clfd_jax.running import compile_cache

    compile_cache.enable()
    if argv[:1] == ["sweep"]:
        return sweep_main(argv[1:])
    if argv[:1] == ["eval"]:
        from clfd_jax.running import policy_io

        return policy_io.main(argv[1:])
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default=None,
                   help=f"YAML run config (default: {QUICKSTART}; with --task or --method: configs/defaults.yaml)")
    add_setting_arguments(p)
    p.add_argument("overrides", nargs="*", help="section.key=value, e.g. run.seed=2 learner.batch_size=256")
    p.add_argument("--resume", metavar="RUN_DIR", default=None,
                   help="continue the run in RUN_DIR from its newest checkpoint (its own config.yaml is used)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (e.g. for logs)")
    args = p.parse_intermixed_args(argv)

    from clfd_jax.config import CONFIG_DIR, ConfigError, load_config, paper_setting

    overrides = list(args.overrides)
    if args.resume:
        given = _base_options(args)
        error = _not_a_run(pathlib.Path(args.resume)) or (
            given and f"--resume uses the run's own config.yaml; drop {' and '.join(given)}")
        if error:
            print(f"error: {error}", file=sys.stderr)
            return 2
    if args.resume and (pathlib.Path(args.resume) / "sweep.yaml").is_file():
        return resume_sweep(pathlib.Path(args.resume), overrides, progress=not args.no_progress)
    if args.resume:
        run_dir = pathlib.Path(args.resume)
        path = str(run_dir / "config.yaml")
        declared = [o.split("=", 1)[0] for o in overrides]  # a key newer than the run: the value it ran with
        overrides = [f"run.out_dir={run_dir.parent}", f"run.name={run_dir.name}", *overrides]
    else:
        path = args.config or (None if args.task or args.method else str(CONFIG_DIR / "quickstart.yaml"))
        overrides, declared = [*paper_setting(args.task, args.method), *overrides], ()
    try:
        cfg = load_config(path, overrides)
    except ConfigError as e:
        print(f"config error: {e}", file=sys.stderr)
        return 2
    from clfd_jax.running import runner
    from envs.demo_pool import DemoPoolError

    try:
        summary = runner.run(cfg, progress=not args.no_progress, resume=bool(args.resume),
                             declared=declared)
    except (DemoPoolError, runner.TrainingDiverged, runner.ResumeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(human_summary(summary))
    return 0


def add_setting_arguments(p: argparse.ArgumentParser) -> None:
    """``--task`` and ``--method``: the paper's setting of a task and method."""
    p.add_argument("--task", default=None, help="short task name, e.g. push_v0: env.task (its paper setting)")
    p.add_argument("--method", default=None, help="method name, e.g. clfd: method.name (its paper setting)")


def _base_options(args) -> list[str]:
    """The options a resume refuses: what the run or sweep was started from is its own."""
    return [f"--{name}" for name in ("config", "task", "method") if getattr(args, name)]


def human_summary(s: dict) -> str:
    """What a run came to, in a few lines for the terminal (the whole record is ``summary.json``)."""
    conv = (f"converged at {s['convergence_step']:,} env steps" if s.get("convergence_step") is not None
            else f"not converged ({s.get('convergence_note') or 'no note'})")
    lines = [f"{s['run']}: {s['method']} on {s['task']}, seed {s['seed']}, {s['env_steps']:,} env steps",
             f"  success: final {s['final_success']:.2f}, best {s['best_success']:.2f}; {conv}"]
    if "queries" in s:
        lines.append(f"  queried demos: {len(s['queries'])}")
    lines.append(f"  files: {s['out_dir']} (summary.json, metrics.jsonl, learning_curve.png)")
    return "\n".join(lines)


def _not_a_run(run_dir: pathlib.Path) -> str | None:
    """Why ``--resume run_dir`` cannot resume anything (None when it holds a run or a sweep)."""
    if (run_dir / "config.yaml").is_file() or (run_dir / "sweep.yaml").is_file():
        return None
    if run_dir.is_dir():
        return f"{run_dir} holds no run to resume (no config.yaml or sweep.yaml)"
    parent = run_dir.parent
    runs = sorted(p.name for p in parent.iterdir() if (p / "config.yaml").is_file() or (p / "sweep.yaml").is_file()) \
        if parent.is_dir() else []
    return f"no run folder {run_dir}" + (f"; runs in {parent}: {', '.join(runs)}" if runs else "")


def resume_sweep(run_dir: pathlib.Path, overrides: list[str], progress: bool) -> int:
    from clfd_jax.running import runner, sweep

    if overrides:
        print(f"error: a sweep resumes exactly as it was started; drop the overrides {overrides}", file=sys.stderr)
        return 2
    try:
        summary = sweep.resume_sweep(run_dir, progress=progress)
    except (sweep.GridError, runner.ResumeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print("summary: " + json.dumps({k: v for k, v in summary.items() if k != "table"}))
    return 0


if __name__ == "__main__":
    from clfd_jax.running.cli import run_main

    run_main(main)
