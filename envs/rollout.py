"""A jittable, vmappable episode runner shared by demonstrators and learners.

A policy is ``policy(carry, env_state, key) -> (action, carry)``: it sees the full Brax state,
so scripted demonstrators can use privileged information while learned policies read
``env_state.obs``. Episodes end at different steps; the runner freezes the env once it is done
(fixed shapes for vmap) and marks the padding, so only real steps are ever used.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

from envs.base import ObstacleEnv
from envs.trajectory import Trajectory

Policy = Callable[[Any, Any, jax.Array], tuple[jax.Array, Any]]


def run_episode(env: ObstacleEnv, policy: Policy, carry0: Any, start: jax.Array, key: jax.Array) -> Trajectory:
    """Runs one episode of at most ``env.spec.horizon`` steps from ``start``."""
    reset_key, step_key = jax.random.split(key)
    state0 = env.reset_to(reset_key, start)

    def body(c, k):
        env_state, carry, alive = c
        action, carry = policy(carry, env_state, k)
        nxt = env.step(env_state, action)
        terminal = jnp.maximum(nxt.metrics["success"], nxt.metrics["touched"])
        record = (env_state.obs, action, nxt.reward, nxt.obs, terminal, alive, env.state_of(env_state.pipeline_state))
        env_state = jax.tree.map(lambda a, b: jnp.where(alive, a, b), nxt, env_state)
        alive = alive & (nxt.done == 0)
        return (env_state, carry, alive), record

    keys = jax.random.split(step_key, env.spec.horizon)
    (final, _, _), (obs, action, reward, next_obs, done, valid, states) = jax.lax.scan(
        body, (state0, carry0, jnp.array(True)), keys
    )
    states = jnp.concatenate([states, env.state_of(final.pipeline_state)[None]], axis=0)
    length = jnp.sum(valid).astype(jnp.int32)
    # Zero the padding so that a padded step can never masquerade as data.
    mask = valid.astype(jnp.float32)
    return Trajectory(
        obs=obs * mask[:, None],
        action=action * mask[:, None],
        reward=reward * mask,
        next_obs=next_obs * mask[:, None],
        done=done * mask,
        valid=valid,
        states=states,
        length=length,
        success=final.metrics["success"] > 0,
    )
