"""What a sweep's checkpoint costs: ``RunCheckpoints.save`` of 10 runs' roll-out buffers.

    python -m bench checkpoint [--capacities 1000000,82000] [--runs 10] [--filled 60000]

A sweep saves its batch's whole state after every segment. Its roll-out buffers are most of it:
``learner.buffer_capacity`` rows (1M by default) per run, of which a ReachV0 reproduction run
fills ~60k. This saves such a state (``--runs`` runs, ReachV0's observation size, the first
``--filled`` rows of each buffer filled with noise) three times per capacity and reports the
seconds per save and the checkpoint's size on disk (orbax writes only chunks that are not all
zeros).
"""

from __future__ import annotations

import pathlib
import shutil
import tempfile

import jax
import jax.numpy as jnp
import numpy as np

from bench import common
from clfd_jax.agents import buffers
from clfd_jax.running.checkpoint import RunCheckpoints

OBS_SIZE = 10  # ReachWithObstacleV0


def state_of(capacity: int, runs: int, filled: int):
    rng = np.random.default_rng(0)

    def fill(x):
        x = np.array(x)
        if x.ndim >= 1 and x.shape[0] == capacity:
            x[:filled] = rng.standard_normal(x[:filled].shape).astype(x.dtype)
        return jnp.asarray(x)

    one = jax.tree.map(fill, buffers.ReplayBuffer.create(capacity, OBS_SIZE))
    return jax.block_until_ready(jax.tree.map(lambda x: jnp.stack([x] * runs), one))


def main(argv: list[str]) -> dict:
    p = common.parser(__name__, __doc__)
    p.add_argument("--capacities", default="1000000,82000")
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--filled", type=int, default=60_000)
    a = p.parse_args(argv)
    if a.quick:
        a.capacities, a.runs, a.filled = "2000", 2, 500
    rec = common.Record(__name__, argv, {"capacities": a.capacities, "runs": a.runs, "filled": a.filled,
                                         "obs_size": OBS_SIZE}, a.out)
    rows = []
    for capacity in (int(c) for c in a.capacities.split(",")):
        state = state_of(capacity, a.runs, a.filled)
        folder = pathlib.Path(tempfile.mkdtemp(prefix="bench_checkpoint_"))
        ckpts, seconds = RunCheckpoints(folder), []
        for step in (1, 2, 3):
            t, _ = common.timed(lambda step=step: ckpts.save(step, {"state": state}, {"step": step}), repeats=0)
            seconds.append(round(t["first_s"], 3))
        ckpts.close()
        on_disk = sum(f.stat().st_size for f in (folder / "checkpoints" / "3").rglob("*") if f.is_file())
        shutil.rmtree(folder)
        row = {"capacity": capacity, "state_mb": round(sum(x.nbytes for x in jax.tree.leaves(state)) / 2**20),
               "save_s": seconds, "on_disk_mb": round(on_disk / 2**20, 1)}
        print(row, flush=True)
        rows.append(row)
        rec.save(rows)
    return rec.data
