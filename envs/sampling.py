"""Fixed-shape rejection sampling of valid starts (jittable: no data-dependent shapes)."""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from envs.base import ObstacleEnv


def rejection_sample(
    key: jax.Array, propose: Callable[[jax.Array], jax.Array], is_valid: Callable[[jax.Array], jax.Array], n: int,
    oversample: int = 8,
) -> tuple[jax.Array, jax.Array]:
    """``n`` samples of ``propose(key)`` that pass ``is_valid``, from ``n * oversample`` proposals.

    Returns (samples [n, ...], ok [n]): where too few proposals were valid, the remaining
    rows repeat valid ones if there are any, and ``ok`` is False for them.
    """
    cands = jax.vmap(propose)(jax.random.split(key, n * oversample))
    valid = jax.vmap(is_valid)(cands)
    order = jnp.argsort(~valid, stable=True)  # valid proposals first, in proposal order
    n_valid = jnp.sum(valid)
    idx = jnp.where(jnp.arange(n) < n_valid, order[:n], order[jnp.arange(n) % jnp.maximum(n_valid, 1)])
    return cands[idx], jnp.arange(n) < n_valid


def uniform_start(env: ObstacleEnv, key: jax.Array) -> jax.Array:
    """A start uniform over the task's start area (not only the start line); may be invalid.

    Reach: EE xy over the area at the start line's height. Push: cube xy over the area, EE
    anywhere in the area between the table and the neutral height.
    """
    s = env.spec
    k1, k2 = jax.random.split(key)
    xy = jax.random.uniform(k1, (2,), minval=-s.start_area_half, maxval=s.start_area_half)
    if s.kind == "reach":
        return jnp.concatenate([xy, jnp.array([s.start_z])])
    ee = jax.random.uniform(
        k2, (3,), minval=jnp.array([-s.start_area_half, -s.start_area_half, s.ee_low[2]]),
        maxval=jnp.array([s.start_area_half, s.start_area_half, s.ee_neutral[2]]),
    )
    return jnp.concatenate([xy, jnp.array([s.cube_half]), ee])


def valid_uniform_starts(env: ObstacleEnv, key: jax.Array, n: int) -> tuple[jax.Array, jax.Array]:
    return rejection_sample(key, lambda k: uniform_start(env, k), env.is_valid_start, n)
