"""Learning-curve benchmark: one config, several seeds, success rate vs env steps.

    python bench/learning_curve.py --config configs/reach_v0/clfd.yaml --seeds 0,1,2,3,4 \\
        --out bench/results/clfd_reach_v0.json [section.key=value ...]

Seeds run one after another in one process and share one compiled ``Trainer``
(``clfd_jax.curves.run_seeds``). The JSON holds per seed the evaluation curve, the final and
best success, the convergence step (``clfd_jax.analysis.convergence_step``) and the first env
step at which the success rate reached ``--target``. Runs go to a fresh temporary folder
unless ``run.out_dir=...`` is given. Figures and tables: ``python -m clfd_jax.report``.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # `python bench/learning_curve.py` from the repo root
    sys.path.insert(0, str(ROOT))

from clfd_jax.curves import run_seeds  # noqa: E402


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True)
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--target", type=float, default=0.95)
    p.add_argument("--out", required=True)
    p.add_argument("overrides", nargs="*")
    a = p.parse_args(argv)
    overrides = list(a.overrides)
    if not any(o.startswith("run.out_dir=") for o in overrides):
        overrides.append(f"run.out_dir={tempfile.mkdtemp(prefix='learning_curve_')}")
    return run_seeds(a.config, [int(s) for s in a.seeds.split(",")], overrides, pathlib.Path(a.out), a.target)


if __name__ == "__main__":
    main()
