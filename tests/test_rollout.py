"""Roll-outs that stop once every episode of their batch is over give exactly the full-horizon
roll-outs' trajectories (``envs.rollout.run_episodes``, ``train.rollout_chunk``)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from envs import oracle
from envs.rollout import run_episodes


def test_stopping_when_the_batch_is_over_changes_nothing(fns):
    env = fns("ReachWithObstacleV0").env
    policy = oracle.make_policy(env, noise=0.3, speed=1.0)
    starts = jax.vmap(env.sample_start)(jax.random.split(jax.random.PRNGKey(3), 4))
    keys = jax.random.split(jax.random.PRNGKey(4), 4)
    full = jax.jit(lambda s, k: run_episodes(env, policy, jnp.zeros(3), s, k))(starts, keys)
    assert bool(jnp.all(full.length < env.spec.horizon)), "the batch must end early for the test to mean anything"
    # chunk 16: the horizon (120) is not a multiple of it (the last chunk runs past the horizon)
    early = jax.jit(lambda s, k: run_episodes(env, policy, jnp.zeros(3), s, k, chunk=16))(starts, keys)
    for name, a, b in zip(full.__dataclass_fields__, jax.tree.leaves(full), jax.tree.leaves(early)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=name)
