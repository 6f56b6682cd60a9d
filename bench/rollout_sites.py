"""What each roll-out call site adds to a program's compile time, and what one shared site would save.

    python bench/rollout_sites.py --out bench/results/rollout_sites_cpu.json [--chunk 10] [--sites 1,2,3]

XLA compiles every call site of a function separately (jit inlines, nothing is deduplicated), so
a clfd iteration, which rolls out three times (candidate evaluation, training, post-update
evaluation), holds three copies of the MJX step; a sweep segment adds the evaluation protocol's
fourth. This compiles programs of S roll-outs of ``--batch`` ReachV0 episodes in a row (each one's
starts depend on the previous one's last observations, times 0, so XLA can neither drop nor
merge them; a policy that holds still runs every episode the whole horizon), against one program in
which a single roll-out site runs S times inside a ``lax.fori_loop`` (the shape a shared-site
iteration would have). Reported per program: lowering + XLA compile seconds, and one call's time.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import envs  # noqa: E402
from bench.clfd_iteration import timed  # noqa: E402
from bench.machine import machine_info  # noqa: E402
from bench.rollout_chunk import still  # noqa: E402
from envs.rollout import run_episodes  # noqa: E402


def compiled(fn, *args):
    """(compiled program, seconds to lower and compile it)."""
    t = time.perf_counter()
    program = jax.jit(fn).lower(*args).compile()
    return program, time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="ReachWithObstacleV0")
    p.add_argument("--batch", type=int, default=20, help="episodes per roll-out (clfd's n_train)")
    p.add_argument("--chunk", type=int, default=10, help="train.rollout_chunk of the roll-outs")
    p.add_argument("--sites", default="1,2,3", help="comma-separated numbers of roll-outs per program")
    p.add_argument("--out", type=pathlib.Path, required=True)
    a = p.parse_args()
    env = envs.make(a.task)
    starts = jax.vmap(env.sample_start)(jax.random.split(jax.random.PRNGKey(0), a.batch))
    key = jax.random.PRNGKey(1)

    def rollout(s, k):  # the same starts, made to depend on this roll-out's result (0 x its last observations)
        traj = run_episodes(env, still, jnp.zeros(3), s, jax.random.split(k, a.batch), a.chunk)
        return s.at[:, :3].add(0.0 * traj.obs[:, -1, :3])

    def in_a_row(n):
        def fn(s, k):
            for i in range(n):
                s = rollout(s, jax.random.fold_in(k, i))
            return s
        return fn

    def in_a_loop(n):
        return lambda s, k: jax.lax.fori_loop(0, n, lambda i, s: rollout(s, jax.random.fold_in(k, i)), s)

    results = []
    for n in (int(x) for x in a.sites.split(",")):
        for layout, make in (("sites in a row", in_a_row), ("one site in a loop", in_a_loop)):
            if layout == "one site in a loop" and n == 1:
                continue
            program, compile_s = compiled(make(n), starts, key)
            row = {"roll_outs": n, "layout": layout, "compile_s": round(compile_s, 2),
                   "call_s": round(timed(program, starts, key, repeats=1)["best_s"], 4)}
            print(json.dumps(row), flush=True)
            results.append(row)
    record = {"machine": machine_info(), "task": a.task, "batch": a.batch, "chunk": a.chunk, "results": results}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
