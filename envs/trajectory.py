"""Fixed-length padded episodes: the one format demos and roll-outs share."""

from __future__ import annotations

import jax
from flax import struct


@struct.dataclass
class Trajectory:
    """One episode padded to the task horizon T (leading batch axes allowed).

    ``done`` marks a *terminal* step (success or a touch: no bootstrapping past it); reaching
    the time limit is not terminal (the time feature keeps the state Markov). Steps at index
    >= ``length`` are padding: ``valid`` is False there and they must never enter a buffer.
    ``states[t]`` is the start vector (``env.state_of``) before step t, and ``states[length]``
    the final state, so any state along the episode can be restarted with ``env.reset_to``.
    """

    obs: jax.Array  # [T, obs_size]
    action: jax.Array  # [T, 3]
    reward: jax.Array  # [T]
    next_obs: jax.Array  # [T, obs_size]
    done: jax.Array  # [T] float, 1 at a terminal step
    valid: jax.Array  # [T] bool
    states: jax.Array  # [T + 1, start_size]
    length: jax.Array  # () int32, number of real steps
    success: jax.Array  # () bool
