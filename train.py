"""clfd-jax command line: one training run from a YAML config plus `section.key=value` overrides.

    python train.py                                        # quick AWAC run on ReachWithObstacleV0 (~5 min, CPU)
    python train.py --config configs/push_v1/awac.yaml run.seed=3 learner.utd=2
    python train.py --resume runs/reach_v0_clfd_s0 [run.total_env_steps=100000]

Writes runs/<run>/{config.yaml, metrics.jsonl, tb/, summary.json} and prints a summary line.
The oracle and demo pool have their own CLI: `python -m envs.demo_pool`, `python -m envs.view`.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

QUICKSTART = "configs/quickstart.yaml"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default=None, help=f"YAML run config (default: {QUICKSTART})")
    p.add_argument("overrides", nargs="*", help="section.key=value, e.g. run.seed=2 learner.batch_size=256")
    p.add_argument("--resume", metavar="RUN_DIR", default=None,
                   help="continue the run in RUN_DIR from its newest checkpoint (its own config.yaml is used)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (e.g. for logs)")
    args = p.parse_args(argv)

    from clfd_jax.config import CONFIG_DIR, ConfigError, load_config

    overrides = list(args.overrides)
    if args.resume:
        run_dir = pathlib.Path(args.resume)
        if args.config:
            print("error: --resume uses the run's own config.yaml; drop --config", file=sys.stderr)
            return 2
        path = str(run_dir / "config.yaml")
        overrides = [f"run.out_dir={run_dir.parent}", f"run.name={run_dir.name}", *overrides]
    else:
        path = args.config or str(CONFIG_DIR / "quickstart.yaml")
    try:
        cfg = load_config(path, overrides)
    except ConfigError as e:
        print(f"config error: {e}", file=sys.stderr)
        return 2
    from clfd_jax import runner
    from envs.demo_pool import DemoPoolError

    try:
        summary = runner.run(cfg, progress=not args.no_progress, resume=bool(args.resume))
    except (DemoPoolError, runner.TrainingDiverged, runner.ResumeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print("summary: " + json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
