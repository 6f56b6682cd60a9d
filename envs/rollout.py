"""A jittable, vmappable episode runner shared by demonstrators and learners.

A policy is ``policy(carry, env_state, key) -> (action, carry)``: it sees the full Brax state,
so scripted demonstrators can use privileged information while learned policies read
``env_state.obs``. Episodes end at different steps; the runner freezes the env once it is done
(fixed shapes for vmap) and marks the padding, so only real steps are ever used.
``run_episodes`` runs a batch, optionally stopping once every episode of it is over.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

from envs.base import ObstacleEnv
from envs.trajectory import Trajectory

Policy = Callable[[Any, Any, jax.Array], tuple[jax.Array, Any]]


def _step(env: ObstacleEnv, policy: Policy):
    """One env step of an episode; a finished episode stays frozen (its rows are padding)."""

    def body(c, k):
        env_state, carry, alive = c
        action, carry = policy(carry, env_state, k)
        nxt = env.step(env_state, action)
        terminal = jnp.maximum(nxt.metrics["success"], nxt.metrics["touched"])
        record = (env_state.obs, action, nxt.reward, nxt.obs, terminal, alive, env.state_of(env_state.pipeline_state))
        env_state = jax.tree.map(lambda a, b: jnp.where(alive, a, b), nxt, env_state)
        alive = alive & (nxt.done == 0)
        return (env_state, carry, alive), record

    return body


def _trajectory(env: ObstacleEnv, final, records) -> Trajectory:
    """One episode's ``Trajectory`` from its final env state and its per-step records [T, ...]."""
    obs, action, reward, next_obs, done, valid, states = records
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


def _keys(key: jax.Array, horizon: int) -> tuple[jax.Array, jax.Array]:
    reset_key, step_key = jax.random.split(key)
    return reset_key, jax.random.split(step_key, horizon)


def run_episode(env: ObstacleEnv, policy: Policy, carry0: Any, start: jax.Array, key: jax.Array,
                active: jax.Array | bool = True) -> Trajectory:
    """Runs one episode of at most ``env.spec.horizon`` steps from ``start`` (an episode that is
    not ``active`` is over before its first step: length 0, all rows padding)."""
    reset_key, keys = _keys(key, env.spec.horizon)
    state0 = env.reset_to(reset_key, start)
    (final, _, _), records = jax.lax.scan(_step(env, policy), (state0, carry0, jnp.asarray(active, bool)), keys)
    return _trajectory(env, final, records)


def run_episodes(
    env: ObstacleEnv, policy: Policy, carry0: Any, starts: jax.Array, keys: jax.Array, chunk: int = 0,
    active: jax.Array | None = None,
) -> Trajectory:
    """``vmap(run_episode)`` over starts [N, d] and keys [N]: a batch of episodes [N, T].
    ``active`` [N] (default all): the others are over before their first step (length 0), so a
    caller that discards some episodes of a fixed-shape batch does not make the batch wait for them.

    ``chunk`` > 0 stops after the first chunk of that many steps at whose end every episode is
    over: the same result (finished episodes are frozen padding), at about the cost of the
    longest episode rather than the horizon (frozen steps in contact still keep the solver busy),
    for ~4 s more compilation per roll-out program on the CPU (``train.rollout_chunk``)."""
    horizon, n = env.spec.horizon, starts.shape[0]
    active = jnp.ones(n, bool) if active is None else jnp.asarray(active, bool)
    if chunk <= 0:
        return jax.vmap(lambda s, k, a: run_episode(env, policy, carry0, s, k, a))(starts, keys, active)
    n_chunks = -(-horizon // chunk)
    reset_keys, step_keys = jax.vmap(lambda k: _keys(k, horizon))(keys)  # the keys run_episode uses
    step_keys = jnp.swapaxes(step_keys, 0, 1)  # [T, N]; padded to whole chunks (no episode is alive past T)
    step_keys = jnp.concatenate([step_keys, jnp.repeat(step_keys[-1:], n_chunks * chunk - horizon, axis=0)])
    state0 = jax.vmap(env.reset_to)(reset_keys, starts)
    carry = jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *jnp.shape(x))), carry0)
    step = jax.vmap(_step(env, policy))
    c0 = (state0, carry, active)
    shapes = jax.eval_shape(step, c0, step_keys[0])[1]
    records0 = jax.tree.map(lambda x: jnp.zeros((n_chunks * chunk, *x.shape), x.dtype), shapes)

    def body(loop):
        j, c, records = loop
        keys_j = jax.lax.dynamic_slice_in_dim(step_keys, j * chunk, chunk)
        c, out = jax.lax.scan(step, c, keys_j)
        records = jax.tree.map(lambda r, o: jax.lax.dynamic_update_slice_in_dim(r, o, j * chunk, 0), records, out)
        return j + 1, c, records

    def running(loop):
        j, (_, _, alive), _ = loop
        return (j < n_chunks) & jnp.any(alive)

    _, (final, _, _), records = jax.lax.while_loop(running, body, (jnp.zeros((), jnp.int32), c0, records0))
    records = jax.tree.map(lambda r: jnp.swapaxes(r[:horizon], 0, 1), records)  # [N, T, ...]
    *rest, valid, states = records
    # Rows never stepped (after the exit) hold what the frozen episode would have recorded: its final state.
    last = jax.vmap(env.state_of)(final.pipeline_state)
    states = jnp.where(valid[..., None], states, last[:, None])
    return jax.vmap(lambda f, r: _trajectory(env, f, r))(final, (*rest, valid, states))
