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


def valid_uniform_starts(env: ObstacleEnv, key: jax.Array, n: int) -> tuple[jax.Array, jax.Array]:
    """``n`` valid starts uniform over the task's start area (``env.uniform_start``)."""
    return rejection_sample(key, env.uniform_start, env.is_valid_start, n)
