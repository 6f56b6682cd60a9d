"""A jittable, vmappable episode runner shared by demonstrators and learners.

A policy is ``policy(carry, env_state, key) -> (action, carry)``: it sees the full Brax state,
so scripted demonstrators can use privileged information while learned policies read
``env_state.obs``. Episodes end at different steps; the runner writes each step into arrays of
the horizon's length (fixed shapes for vmap), marks the padding, so only real steps are ever
used, and stops stepping once the episode is over: under ``vmap`` the loop ends when every
episode of the batch has, so a batch of short (successful) episodes costs only its longest one.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

from envs.base import ObstacleEnv
from envs.trajectory import Trajectory

Policy = Callable[[Any, Any, jax.Array], tuple[jax.Array, Any]]


def run_episode(
    env: ObstacleEnv, policy: Policy, carry0: Any, start: jax.Array, key: jax.Array, alive: jax.Array | bool = True
) -> Trajectory:
    """Runs one episode of at most ``env.spec.horizon`` steps from ``start``. ``alive=False``
    simulates nothing (a slot kept only for fixed shapes: length 0, no success)."""
    horizon = env.spec.horizon
    reset_key, step_key = jax.random.split(key)
    state0 = env.reset_to(reset_key, start)
    keys = jax.random.split(step_key, horizon)

    def one_step(env_state, carry, k):
        action, carry = policy(carry, env_state, k)
        nxt = env.step(env_state, action)
        terminal = jnp.maximum(nxt.metrics["success"], nxt.metrics["touched"])
        record = (env_state.obs, action, nxt.reward, nxt.obs, terminal, env.state_of(env_state.pipeline_state))
        return nxt, carry, record

    # A while_loop, not a scan over the horizon: it stops at the episode's end (the saving is
    # the point). The record arrays are preallocated from one step's shapes.
    shapes = jax.eval_shape(one_step, state0, carry0, keys[0])[2]
    records0 = jax.tree.map(lambda x: jnp.zeros((horizon, *x.shape), x.dtype), shapes)

    def body(c):
        t, env_state, carry, _, records = c
        nxt, carry, record = one_step(env_state, carry, keys[t])
        records = jax.tree.map(lambda buf, r: buf.at[t].set(r), records, record)
        return t + 1, nxt, carry, nxt.done == 0, records

    def running(c):
        t, _, _, still, _ = c
        return still & (t < horizon)

    length, final, _, _, records = jax.lax.while_loop(
        running, body, (jnp.zeros((), jnp.int32), state0, carry0, jnp.asarray(alive), records0)
    )
    obs, action, reward, next_obs, done, states = records
    valid = jnp.arange(horizon) < length
    # Before step t >= length the env sits in its final state (as a frozen env would).
    final_state = env.state_of(final.pipeline_state)
    states = jnp.where(valid[:, None], states, final_state[None])
    states = jnp.concatenate([states, final_state[None]], axis=0)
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
        success=(final.metrics["success"] > 0) & (length > 0),
    )
