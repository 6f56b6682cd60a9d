"""What a sweep's checkpoint costs: ``RunCheckpoints.save`` of 10 runs' roll-out buffers.

    python bench/checkpoint_cost.py --out bench/results/checkpoint_cost_cpu.json

A sweep saves its batch's whole state after every segment. Its roll-out buffers are most of it:
``learner.buffer_capacity`` rows (1M by default) per run, of which a ReachV0 reproduction run
fills ~60k. This saves such a state (10 runs, ReachV0's observation size, the first 60k rows of
each buffer filled with noise) three times per capacity and reports the seconds per save and the
checkpoint's size on disk (orbax writes only chunks that are not all zeros).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from bench.machine import machine_info  # noqa: E402
from clfd_jax import buffers  # noqa: E402
from clfd_jax.checkpoint import RunCheckpoints  # noqa: E402


def state_of(capacity: int, runs: int, filled: int, obs_size: int):
    rng = np.random.default_rng(0)

    def fill(x):
        x = np.array(x)
        if x.ndim >= 1 and x.shape[0] == capacity:
            x[:filled] = rng.standard_normal(x[:filled].shape).astype(x.dtype)
        return jnp.asarray(x)

    one = jax.tree.map(fill, buffers.ReplayBuffer.create(capacity, obs_size))
    return jax.block_until_ready(jax.tree.map(lambda x: jnp.stack([x] * runs), one))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--capacities", default="1000000,82000")
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--filled", type=int, default=60_000)
    p.add_argument("--out", type=pathlib.Path, required=True)
    a = p.parse_args()
    rows = []
    for capacity in (int(c) for c in a.capacities.split(",")):
        state = state_of(capacity, a.runs, a.filled, obs_size=10)
        folder = pathlib.Path(tempfile.mkdtemp(prefix="ckpt_cost_"))
        ckpts, seconds = RunCheckpoints(folder), []
        for step in (1, 2, 3):
            t = time.perf_counter()
            ckpts.save(step, {"state": state}, {"step": step})
            seconds.append(round(time.perf_counter() - t, 3))
        ckpts.close()
        on_disk = sum(f.stat().st_size for f in (folder / "checkpoints" / "3").rglob("*") if f.is_file())
        shutil.rmtree(folder)
        row = {"capacity": capacity, "state_mb": round(sum(x.nbytes for x in jax.tree.leaves(state)) / 2**20),
               "save_s": seconds, "on_disk_mb": round(on_disk / 2**20, 1)}
        print(json.dumps(row), flush=True)
        rows.append(row)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps({"machine": machine_info(), "runs": a.runs, "filled": a.filled, "results": rows}, indent=1))


if __name__ == "__main__":
    main()
