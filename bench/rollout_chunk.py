"""What stopping roll-outs early saves: one batch of episodes, whole horizon vs ``chunk``-step chunks.

    python bench/rollout_chunk.py --out bench/results/rollout_chunk_cpu.json [--batch 200] [--chunks 0,10,20]

A training or evaluation roll-out (``Trainer.rollouts``) simulates ``env.spec.horizon`` steps
for every episode of its batch, also after the episode ended (fixed shapes; the frozen steps
are padding). Once a policy succeeds fast that is most of the work of an iteration: e.g. 20
ReachV0 episodes of ~20 steps simulate 2,400 steps for ~400 real ones. ``run_episodes(...,
chunk=k)`` stops after the first k-step chunk at whose end every episode is over, with the
same result (``tests/test_rollout.py``). This times one jitted roll-out of ``--batch``
episodes of ReachWithObstacleV0 per chunk setting, for two policies: the oracle (episodes end
at success, the converged regime) and a policy that holds still (every episode runs the whole
horizon: what the loop costs when nothing can be skipped). Reported per (policy, chunk): the
compile time (first call minus the best), the best of ``--repeats`` calls, the episodes' mean
and longest length, and the speed-up over chunk 0.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import jax
import jax.numpy as jnp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import envs  # noqa: E402
from bench.clfd_iteration import timed  # noqa: E402
from bench.machine import machine_info  # noqa: E402
from envs import oracle  # noqa: E402
from envs.rollout import run_episodes  # noqa: E402


def still(carry, env_state, key):
    """Holds the hand where it is: no episode ends before the horizon."""
    return jnp.zeros(3), carry


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="ReachWithObstacleV0")
    p.add_argument("--batch", type=int, default=200, help="episodes per roll-out (a 10-run sweep's 20 each: 200)")
    p.add_argument("--chunks", default="0,10,20", help="comma-separated chunk lengths (0: the whole horizon)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", type=pathlib.Path, required=True)
    a = p.parse_args()
    env = envs.make(a.task)
    starts = jax.vmap(env.sample_start)(jax.random.split(jax.random.PRNGKey(0), a.batch))
    keys = jax.random.split(jax.random.PRNGKey(1), a.batch)
    policies = {"oracle": (oracle.make_policy(env, noise=0.2, speed=1.0), jnp.zeros(3)), "still": (still, jnp.zeros(3))}
    results = []
    for name, (policy, carry0) in policies.items():
        base = None
        for chunk in (int(c) for c in a.chunks.split(",")):
            fn = jax.jit(lambda s, k, chunk=chunk, policy=policy, carry0=carry0: run_episodes(env, policy, carry0, s, k, chunk))
            t = timed(fn, starts, keys, repeats=a.repeats)
            best, traj = t["best_s"], fn(starts, keys)
            base = best if chunk == 0 else base
            row = {"policy": name, "chunk": chunk, "compile_s": round(t["compile_s"], 2), "best_s": round(best, 4),
                   "mean_length": round(float(jnp.mean(traj.length)), 1), "max_length": int(jnp.max(traj.length)),
                   "speedup_vs_chunk0": round(base / best, 2) if base else None}
            print(json.dumps(row), flush=True)
            results.append(row)
    record = {"machine": machine_info(), "task": a.task, "batch": a.batch, "horizon": env.spec.horizon, "results": results}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
