"""Roll-outs that stop once every episode of their batch is over give exactly the full-horizon
roll-outs' trajectories (``envs.rollout.run_episodes``, ``train.rollout_chunk``). On the point
hand: the runner's bookkeeping is the same for every env."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from envs import oracle
from envs.rollout import run_episodes


def test_stopping_when_the_batch_is_over_changes_nothing(fns):
    env = fns("PointReachV0").env
    policy = oracle.make_policy(env, noise=0.3, speed=1.0)
    starts = jax.vmap(env.sample_start)(jax.random.split(jax.random.PRNGKey(3), 4))
    keys = jax.random.split(jax.random.PRNGKey(4), 4)
    full = jax.jit(lambda s, k: run_episodes(env, policy, jnp.zeros(3), s, k))(starts, keys)
    assert bool(jnp.all(full.length < env.spec.horizon)), "the batch must end early for the test to mean anything"
    # chunk 16: the horizon (120) is not a multiple of it (the last chunk runs past the horizon)
    early = jax.jit(lambda s, k: run_episodes(env, policy, jnp.zeros(3), s, k, chunk=16))(starts, keys)
    for name, a, b in zip(full.__dataclass_fields__, jax.tree.leaves(full), jax.tree.leaves(early)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=name)


def test_inactive_episodes_are_not_simulated_and_leave_the_others_unchanged(fns):
    """clfd's evaluation of K candidate slots passes only the active slots' episodes as active:
    the batch must then end with those (chunked roll-outs) and give them exactly what they got."""
    env = fns("PointReachV0").env
    policy = oracle.make_policy(env, noise=0.3, speed=1.0)
    starts = jax.vmap(env.sample_start)(jax.random.split(jax.random.PRNGKey(3), 4))
    keys = jax.random.split(jax.random.PRNGKey(4), 4)
    active = jnp.array([True, False, True, False])
    full = jax.jit(lambda s, k: run_episodes(env, policy, jnp.zeros(3), s, k))(starts, keys)
    for chunk in (0, 16):
        some = jax.jit(lambda s, k, a, c=chunk: run_episodes(env, policy, jnp.zeros(3), s, k, c, a))(
            starts, keys, active)
        for name, a, b in zip(full.__dataclass_fields__, jax.tree.leaves(full), jax.tree.leaves(some)):
            np.testing.assert_array_equal(np.asarray(a)[np.asarray(active)],
                                          np.asarray(b)[np.asarray(active)], err_msg=name)
        np.testing.assert_array_equal(np.asarray(some.length), np.where(np.asarray(active), np.asarray(full.length), 0))
        idle = ~np.asarray(active)
        assert not np.any(np.asarray(some.valid)[idle]) and not np.any(np.asarray(some.success)[idle])
