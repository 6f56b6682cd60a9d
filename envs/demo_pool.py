"""The paper's demonstration pool: 60 successful demos per task from the task's start line.

The simulated experiments' stand-in for a human expert; it answers a query in the paper's two
ways (EARLY's ``closest_start``, our ``partial_from_closest_state``), in pure JAX.
"""

from __future__ import annotations

import functools
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from envs import oracle
from envs.base import ObstacleEnv
from envs.trajectory import Trajectory

FORMAT_VERSION = 1
POOL_SIZE = 60
_FIELDS = ("obs", "action", "reward", "next_obs", "done", "valid", "states", "length", "success")


class DemoPoolError(ValueError):
    """A demo file that is malformed or made for another task."""


def build(
    env: ObstacleEnv, key: jax.Array, size: int = POOL_SIZE, noise: float | None = None,
    speed: float | None = None, max_rounds: int = 10,
) -> Trajectory:
    """``size`` successful oracle demos from rho_0 (the start line), human-like by default.

    Demos are drawn in batches of ``size``; failures are discarded and more are drawn (at most
    ``max_rounds`` batches), as a person would repeat a failed attempt.
    """
    noise, speed = oracle.human_like(env, noise, speed)
    demo = demonstrator(env, noise, speed)
    kept: list[Trajectory] = []
    n_kept = 0
    for _ in range(max_rounds):
        key, sub = jax.random.split(key)
        batch = demo(jax.random.split(sub, size))
        ok = np.asarray(batch.success)
        kept.append(jax.tree.map(lambda x: np.asarray(x)[ok], batch))
        n_kept += int(ok.sum())
        if n_kept >= size:
            break
    if n_kept < size:
        raise DemoPoolError(f"only {n_kept} of {size} {env.spec.name} demos reached the goal within "
                            f"{env.spec.horizon} steps in {max_rounds} rounds at pace {speed:g} and noise {noise:g}: "
                            f"raise the pace (--speed) or lower the noise (--noise)")
    return jax.tree.map(lambda *xs: jnp.asarray(np.concatenate(xs)[:size]), *kept)


@functools.cache
def demonstrator(env: ObstacleEnv, noise: float, speed: float):
    """The jitted batch of oracle demos from rho_0, one per env and demo style: a sweep builds a
    pool per seed, and a new ``jax.jit`` each time traced and compiled it again (~3-8 s a seed)."""
    return jax.jit(jax.vmap(lambda k: oracle.demonstrate(env, env.sample_start(k), k, noise, speed)))


def _position_distance(states: jax.Array, query: jax.Array) -> jax.Array:
    """Distance on the start vector's first three entries: the position that must reach the goal,
    on which curricula and queries are defined."""
    return jnp.linalg.norm(states[..., :3] - query[:3], axis=-1)


def closest_start(pool: Trajectory, query: jax.Array) -> Trajectory:
    """EARLY's answer: the pool demo whose initial state is closest to ``query``."""
    i = jnp.argmin(_position_distance(pool.states[:, 0], query))
    return jax.tree.map(lambda x: x[i], pool)


def partial_from_closest_state(pool: Trajectory, query: jax.Array, time_index: int) -> Trajectory:
    """Our answer: from the pool state closest to ``query`` to the end of that demo.

    Only real states count (``t < length``). The result is shifted to start at index 0 and
    re-padded, and its time feature (observation entry ``time_index``) is relabelled as if the
    demonstrator had started there, so that it matches what the learner sees from that start.
    """
    n, horizon = pool.reward.shape
    t_idx = jnp.arange(horizon)
    dist = _position_distance(pool.states[:, :horizon], query)
    dist = jnp.where(t_idx[None] < pool.length[:, None], dist, jnp.inf)
    flat = jnp.argmin(dist)
    i, t0 = flat // horizon, flat % horizon
    demo = jax.tree.map(lambda x: x[i], pool)
    length = demo.length - t0
    src = jnp.clip(t_idx + t0, 0, horizon - 1)
    valid = t_idx < length
    mask = valid.astype(jnp.float32)

    def shift(x):
        x = x[src]
        return x * mask.reshape((-1,) + (1,) * (x.ndim - 1))

    obs, next_obs = shift(demo.obs), shift(demo.next_obs)
    steps = t_idx.astype(jnp.float32)
    obs = obs.at[:, time_index].set((1.0 - steps / horizon) * mask)
    next_obs = next_obs.at[:, time_index].set((1.0 - (steps + 1) / horizon) * mask)
    states = demo.states[jnp.clip(jnp.arange(horizon + 1) + t0, 0, demo.length)]
    return Trajectory(
        obs=obs, action=shift(demo.action), reward=shift(demo.reward), next_obs=next_obs, done=shift(demo.done),
        valid=valid, states=states, length=length.astype(jnp.int32), success=demo.success,
    )


def save(path: str | pathlib.Path, pool: Trajectory, task: str) -> None:
    """Writes ``pool`` as an ``.npz`` (the schema ``load`` checks):

        format_version  () int      == FORMAT_VERSION
        task            () str      task name, must match the env it is loaded for
        obs, next_obs   [N, T, obs_size] float32
        action          [N, T, 3] float32
        reward, done    [N, T] float32
        valid           [N, T] bool     True for the first ``length`` steps
        states          [N, T + 1, start_size] float32
        length          [N] int32       1 <= length <= T
        success         [N] bool        all True (the pool keeps successful demos only)
    """
    arrays = {f: np.asarray(getattr(pool, f)) for f in _FIELDS}
    np.savez_compressed(path, format_version=FORMAT_VERSION, task=task, **arrays)


def load(path: str | pathlib.Path, env: ObstacleEnv) -> Trajectory:
    """Loads and validates a pool for ``env``; any problem raises ``DemoPoolError`` saying what."""
    path = pathlib.Path(path)
    hint = f"rebuild it with `python -m envs.demo_pool --task {env.spec.name} --out {path}`"
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
    except FileNotFoundError:
        raise DemoPoolError(f"demo file {path} does not exist; {hint}") from None
    except Exception as e:  # zipfile / pickle / format errors all mean the same to the user
        raise DemoPoolError(f"demo file {path} is not a readable .npz ({e}); {hint}") from None
    missing = [k for k in ("format_version", "task", *_FIELDS) if k not in data]
    if missing:
        raise DemoPoolError(f"demo file {path} lacks {missing}; {hint}")
    if int(data["format_version"]) != FORMAT_VERSION:
        raise DemoPoolError(f"demo file {path} has format_version {data['format_version']}, "
                            f"expected {FORMAT_VERSION}; {hint}")
    if str(data["task"]) != env.spec.name:
        raise DemoPoolError(f"demo file {path} is for task {data['task']}, not {env.spec.name}; {hint}")
    n = data["length"].shape[0] if data["length"].ndim == 1 else -1
    horizon, obs_size, start_size = env.spec.horizon, env.observation_size, env.start_size
    expected = {
        "obs": (n, horizon, obs_size), "next_obs": (n, horizon, obs_size), "action": (n, horizon, 3),
        "reward": (n, horizon), "done": (n, horizon), "valid": (n, horizon),
        "states": (n, horizon + 1, start_size), "length": (n,), "success": (n,),
    }
    for k, shape in expected.items():
        if n < 1 or data[k].shape != shape:
            raise DemoPoolError(f"demo file {path}: {k} has shape {data[k].shape}, expected {shape}; {hint}")
    for k in ("obs", "next_obs", "action", "reward", "states"):
        if not np.all(np.isfinite(data[k])):
            raise DemoPoolError(f"demo file {path}: {k} contains NaN or inf; {hint}")
    length = data["length"]
    if np.any(length < 1) or np.any(length > horizon):
        raise DemoPoolError(f"demo file {path}: lengths must be in [1, {horizon}], got {length.min()}..{length.max()}")
    if not np.array_equal(data["valid"], np.arange(horizon)[None] < length[:, None]):
        raise DemoPoolError(f"demo file {path}: valid mask disagrees with length; {hint}")
    if not np.all(data["success"]):
        raise DemoPoolError(f"demo file {path}: {int((~data['success'].astype(bool)).sum())} demos are not successful")
    dtypes = {"valid": jnp.bool_, "success": jnp.bool_, "length": jnp.int32}
    return Trajectory(**{k: jnp.asarray(data[k], dtype=dtypes.get(k, jnp.float32)) for k in _FIELDS})


def main(argv: list[str] | None = None) -> None:
    """CLI: build a task's pool and write it, e.g. `python -m envs.demo_pool --task X --out pool.npz`."""
    import argparse

    import envs

    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("--task", required=True, help=f"one of {', '.join(envs.names())}")
    p.add_argument("--out", required=True, help="output .npz path")
    p.add_argument("--size", type=int, default=POOL_SIZE)
    p.add_argument("--noise", type=float, default=None,
                   help="default: the task kind's human-like share of the pace, its human_noise_share")
    p.add_argument("--speed", type=float, default=None,
                   help="default: the task kind's human-like pace, its human_speed")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    try:
        env = envs.make(a.task)
    except ValueError as e:
        raise SystemExit(f"error: {e}")
    try:
        pool = build(env, jax.random.PRNGKey(a.seed), a.size, a.noise, a.speed)
    except DemoPoolError as e:
        raise SystemExit(f"error: {e}")
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    save(a.out, pool, env.spec.name)
    lengths = np.asarray(pool.length)
    print(f"wrote {a.out}: {a.size} demos of {a.task}, "
          f"length {lengths.min()}-{lengths.max()} (mean {lengths.mean():.1f})")


if __name__ == "__main__":
    main()
