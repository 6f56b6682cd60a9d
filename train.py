"""clfd-jax command line: one training run from a YAML config plus `section.key=value` overrides.

    python train.py                                        # quick AWAC run on ReachWithObstacleV0 (~5 min, CPU)
    python train.py --config configs/push_v1/awac.yaml run.seed=3 learner.utd=2

Writes runs/<run>/{config.yaml, metrics.jsonl, tb/, summary.json} and prints a summary line.
The oracle and demo pool have their own CLI: `python -m envs.demo_pool`, `python -m envs.view`.
"""

from __future__ import annotations

import argparse
import json
import sys

QUICKSTART = "configs/quickstart.yaml"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default=None, help=f"YAML run config (default: {QUICKSTART})")
    p.add_argument("overrides", nargs="*", help="section.key=value, e.g. run.seed=2 learner.batch_size=256")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (e.g. for logs)")
    args = p.parse_args(argv)

    from clfd_jax.config import CONFIG_DIR, ConfigError, load_config

    path = args.config or str(CONFIG_DIR / "quickstart.yaml")
    try:
        cfg = load_config(path, args.overrides)
    except ConfigError as e:
        print(f"config error: {e}", file=sys.stderr)
        return 2
    from clfd_jax import runner
    from envs.demo_pool import DemoPoolError

    try:
        summary = runner.run(cfg, progress=not args.no_progress)
    except (DemoPoolError, runner.TrainingDiverged) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print("summary: " + json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
