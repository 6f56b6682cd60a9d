"""What every learner builds its networks from: the MLP, the critic ensemble, the transition
batch and the Gaussian log-density. Keeping them in one place makes AWAC's, SAC's and DDPGfD-BC's
critics the same module (same parameter tree, same initialisation) wherever the learners agree.

A critic is built from any static config with ``critic_hidden``, ``num_critics``,
``layer_norm`` and ``out_init_scale`` (``awac.AWACConfig``, ``sac.SACConfig``,
``ddpgfd_bc.DDPGfDBCAgentConfig`` all have them).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
from flax import struct

Params = Any  # a flax variables dict, ``{"params": {...}}``

_LOG_2PI = math.log(2.0 * math.pi)


def symmetric_uniform(scale: float):
    """Initialiser U(-scale, scale) (rlkit's ``init_w`` for output layers)."""
    def init(key, shape, dtype=jnp.float32):
        return jax.random.uniform(key, shape, dtype, -scale, scale)

    return init


class MLP(nn.Module):
    """Dense -> [LayerNorm] -> ReLU per hidden layer, then an optional linear output layer."""

    hidden: tuple[int, ...]
    out_size: int | None = None
    layer_norm: bool = False
    out_init_scale: float = 3e-3

    @nn.compact
    def __call__(self, x):
        for i, size in enumerate(self.hidden):
            x = nn.Dense(size, name=f"dense_{i}")(x)
            if self.layer_norm:
                x = nn.LayerNorm(name=f"norm_{i}")(x)
            x = nn.relu(x)
        if self.out_size is not None:
            x = nn.Dense(self.out_size, kernel_init=symmetric_uniform(self.out_init_scale), name="out")(x)
        return x


class QNetwork(nn.Module):
    """Q(s, a) -> [...] (leading axes of obs and action must match)."""

    hidden: tuple[int, ...]
    layer_norm: bool = True
    out_init_scale: float = 3e-3

    @nn.compact
    def __call__(self, obs, action):
        x = jnp.concatenate([obs, action], axis=-1)
        return MLP(self.hidden, 1, self.layer_norm, self.out_init_scale, name="mlp")(x)[..., 0]


class CriticEnsemble(nn.Module):
    """``num_critics`` independent Q networks in one vmapped module: -> [num_critics, ...]."""

    hidden: tuple[int, ...]
    num_critics: int = 2
    layer_norm: bool = True
    out_init_scale: float = 3e-3

    @nn.compact
    def __call__(self, obs, action):
        ensemble = nn.vmap(
            QNetwork,
            variable_axes={"params": 0},
            split_rngs={"params": True},
            in_axes=None,
            out_axes=0,
            axis_size=self.num_critics,
        )
        return ensemble(self.hidden, self.layer_norm, self.out_init_scale, name="ensemble")(obs, action)


def make_critic(cfg) -> CriticEnsemble:
    """The critic ensemble of a learner's static config (see the module docstring)."""
    return CriticEnsemble(cfg.critic_hidden, cfg.num_critics, cfg.layer_norm, cfg.out_init_scale)


def q_values(critic_params: Params, obs: jax.Array, action: jax.Array, cfg) -> jax.Array:
    """Q_i(obs, action) for every critic: [num_critics, ...]."""
    return make_critic(cfg).apply(critic_params, obs, action)


def log_prob(mean: jax.Array, log_std: jax.Array, action: jax.Array) -> jax.Array:
    """log N(action; mean, exp(log_std)^2), summed over the last axis."""
    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * _LOG_2PI, axis=-1)


@struct.dataclass
class Batch:
    """Transitions; ``done`` is 1 at a terminal step (no bootstrap past it)."""

    obs: jax.Array  # [B, obs_size]
    action: jax.Array  # [B, A]
    reward: jax.Array  # [B]
    next_obs: jax.Array  # [B, obs_size]
    done: jax.Array  # [B] float (or bool)


def as_batch(batch: Batch | Mapping | Any) -> Batch:
    """A ``Batch`` from a dict or any object with the five fields (e.g. ``Trajectory``)."""
    if isinstance(batch, Batch):
        return batch
    get = batch.__getitem__ if isinstance(batch, Mapping) else lambda k: getattr(batch, k)
    return Batch(*(get(f.name) for f in dataclasses.fields(Batch)))
