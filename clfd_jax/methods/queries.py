"""What the active methods (clfd, EARLY) share about queries: the query trace (queried starts in
order, with the env step each was answered at)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def empty_trace(budget: int, start_size: int) -> tuple[jax.Array, jax.Array]:
    """(starts [N_d, start_size] NaN, env_steps [N_d] -1): room for every query of the budget."""
    n = max(budget, 1)
    return jnp.full((n, start_size), jnp.nan, jnp.float32), jnp.full((n,), -1, jnp.int32)


def record(starts: jax.Array, env_steps: jax.Array, n_before: jax.Array, new_starts: jax.Array,
           accept: jax.Array, answered_at: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Appends the accepted rows of ``new_starts`` [k, start_size] / ``answered_at`` [k] after the
    ``n_before`` queries already traced (rows past the capacity are dropped)."""
    slot = jnp.where(accept, n_before + jnp.cumsum(accept) - 1, starts.shape[0])
    return starts.at[slot].set(new_starts, mode="drop"), env_steps.at[slot].set(answered_at, mode="drop")


def as_list(starts, env_steps) -> list[dict]:
    """The answered queries as JSON-ready rows (host side)."""
    done = env_steps >= 0
    return [{"env_steps": int(t), "start": q.tolist()} for t, q in zip(env_steps[done], starts[done])]
