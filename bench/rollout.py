"""How fast is a roll-out, and what stopping it early saves: whole horizon vs ``chunk``-step chunks.

    python -m bench rollout [--batch 200] [--chunks 0,10,20]

A roll-out simulates the whole horizon for every episode, also after it ended (fixed shapes); once a
policy succeeds fast that is most of an iteration's work (20 ReachV0 episodes of ~20 steps simulate
2,400 steps for ~400 real ones), which ``run_episodes(..., chunk=k)`` skips.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

import envs
from bench import common
from envs import oracle
from envs.rollout import run_episodes


def still(carry, env_state, key):
    """Holds the hand where it is: no episode ends before the horizon."""
    return jnp.zeros(3), carry


def main(argv: list[str]) -> dict:
    """Per (policy, chunk), one jitted roll-out of ``--batch`` episodes of ``--task``: the compile time
    (first call minus the best), the best of ``--repeats`` calls, the episodes' mean and longest
    length, the speed-up over chunk 0. Policies: the oracle (episodes end at success, the converged
    regime) and ``still`` (every episode runs the whole horizon: nothing can be skipped)."""
    p = common.parser(__name__, __doc__)
    p.add_argument("--task", default="ReachWithObstacleV0")
    p.add_argument("--batch", type=int, default=200, help="episodes per roll-out (a 10-run sweep's 20 each: 200)")
    p.add_argument("--chunks", default="0,10,20", help="comma-separated chunk lengths (0: the whole horizon)")
    p.add_argument("--repeats", type=int, default=3)
    a = p.parse_args(argv)
    if a.quick:
        a.batch, a.chunks, a.repeats = 4, "0,10", 1
    env = envs.make(a.task)
    rec = common.Record(__name__, argv, {"task": a.task, "batch": a.batch, "chunks": a.chunks, "repeats": a.repeats,
                                         "horizon": env.spec.horizon}, a.out)
    starts = jax.vmap(env.sample_start)(jax.random.split(jax.random.PRNGKey(0), a.batch))
    keys = jax.random.split(jax.random.PRNGKey(1), a.batch)
    policies = {"oracle": oracle.make_policy(env, noise=0.2, speed=1.0), "still": still}
    results = []
    for name, policy in policies.items():
        base = None
        for chunk in (int(c) for c in a.chunks.split(",")):
            fn = jax.jit(lambda s, k, chunk=chunk, policy=policy: run_episodes(env, policy, jnp.zeros(3), s, k, chunk))
            t, traj = common.timed(fn, starts, keys, repeats=a.repeats)
            base = t["best_s"] if chunk == 0 else base
            row = {"policy": name, "chunk": chunk, **t, "mean_length": round(float(jnp.mean(traj.length)), 1),
                   "max_length": int(jnp.max(traj.length)),
                   "speedup_vs_chunk0": round(base / t["best_s"], 2) if base else None}
            print({k: row[k] for k in ("policy", "chunk", "compile_s", "best_s", "speedup_vs_chunk0")}, flush=True)
            results.append(row)
            rec.save(results)
    return rec.data
