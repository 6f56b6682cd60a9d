"""clfd-jax command line.

Today it runs the task suite end to end: it rolls out the scripted demonstrator (the stand-in
for the paper's human expert) from the task's own start distribution in one vmapped, jitted
call, reports its success rate, and can write the task's demo pool. The learners (AWAC, the
paper's curriculum method and the baselines) plug in here as they land.

    python train.py                                   # ReachWithObstacleV0, 64 oracle demos
    python train.py --task PushWithObstacleV1 --episodes 256 --pool-out runs/pools/push_v1.npz
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import jax
import numpy as np


def parse_args(argv):
    import envs

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="ReachWithObstacleV0", help=f"one of: {', '.join(envs.names())}")
    p.add_argument("--episodes", type=int, default=64, help="oracle episodes from rho_0, run as one batch")
    p.add_argument("--noise", type=float, default=None, help="oracle noise (default: human-like for the task)")
    p.add_argument("--speed", type=float, default=None, help="oracle speed cap (default: human-like for the task)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--pool-out", default=None, help="also write the task's 60-demo pool (.npz) here")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    import envs
    from envs import demo_pool, oracle

    try:
        env = envs.make(args.task)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    noise, speed = oracle.human_like(env, args.noise, args.speed)
    key = jax.random.PRNGKey(args.seed)
    keys = jax.random.split(key, args.episodes)
    run = jax.jit(jax.vmap(lambda k: oracle.demonstrate(env, env.sample_start(k), k, noise, speed)))
    t0 = time.perf_counter()
    jax.block_until_ready(run(keys))
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    tr = jax.block_until_ready(run(jax.random.split(jax.random.fold_in(key, 1), args.episodes)))
    run_s = time.perf_counter() - t0
    success, length = np.asarray(tr.success), np.asarray(tr.length)
    steps = int(length.sum())
    print(
        f"{args.task}: oracle (noise {noise}, speed {speed}) success {success.mean():.3f} over {args.episodes} "
        f"episodes from rho_0; length {length.mean():.1f} +- {length.std():.1f} steps; "
        f"{steps} env steps in {run_s:.2f} s ({steps / run_s:,.0f} real env steps/s; compile {compile_s:.1f} s)"
    )
    if args.pool_out:
        pool = demo_pool.build(env, jax.random.fold_in(key, 2), noise=noise, speed=speed)
        pathlib.Path(args.pool_out).parent.mkdir(parents=True, exist_ok=True)
        demo_pool.save(args.pool_out, pool, args.task)
        print(f"wrote demo pool {args.pool_out} ({demo_pool.POOL_SIZE} demos)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
