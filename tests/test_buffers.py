"""Replay buffers: masked insert of padded episodes, wrap-around, balanced sampling, jit/vmap."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from clfd_jax.agents import buffers
from clfd_jax.agents.buffers import ReplayBuffer, Transitions
from envs.trajectory import Trajectory

OBS = 4
H = 8  # one horizon and two episodes per insert everywhere: few shapes, few compiles


def make_traj(lengths, horizon=H, start_id=0):
    """Padded episodes whose real steps carry consecutive ids (in obs[..., 0] and reward) and
    whose padding carries -1 everywhere, so any padding in a buffer is visible."""
    lengths = list(lengths) + [0] * (2 - len(lengths))
    n = len(lengths)
    valid = np.arange(horizon)[None, :] < np.asarray(lengths)[:, None]
    ids = np.full((n, horizon), -1.0, np.float32)
    ids[valid] = start_id + np.arange(valid.sum())
    obs = np.repeat(ids[..., None], OBS, axis=-1)
    return Trajectory(
        obs=jnp.asarray(obs),
        action=jnp.asarray(np.repeat(ids[..., None], 3, axis=-1)),
        reward=jnp.asarray(ids),
        next_obs=jnp.asarray(obs + 0.5),
        done=jnp.asarray(np.where(valid, 0.0, -1.0).astype(np.float32)),
        valid=jnp.asarray(valid),
        states=jnp.zeros((n, horizon + 1, 3)),
        length=jnp.asarray(lengths, jnp.int32),
        success=jnp.ones((n,), bool),
    )


add = jax.jit(buffers.add_trajectories)


def test_create_is_empty():
    buf = ReplayBuffer.create(8, OBS)
    assert buf.capacity == 8 and int(buf.size) == 0 and int(buf.insert) == 0
    assert buf.data.obs.shape == (8, OBS) and buf.data.action.shape == (8, 3)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer.create(0, OBS)


def test_padding_never_enters_and_order_is_kept():
    buf = ReplayBuffer.create(16, OBS)
    buf = add(buf, make_traj([3, 6]))  # 9 real steps among 16 rows
    assert int(buf.size) == 9 and int(buf.insert) == 9
    np.testing.assert_array_equal(buf.data.reward[:9], np.arange(9))
    np.testing.assert_array_equal(buf.data.obs[:9, 0], np.arange(9))
    np.testing.assert_array_equal(buf.data.next_obs[:9, 1], np.arange(9) + 0.5)
    np.testing.assert_array_equal(buf.data.done[:9], 0.0)
    # Nothing beyond the filled part was touched, and no padding value (-1) anywhere.
    assert not np.any(np.asarray(buf.data.reward) < 0) and not np.any(np.asarray(buf.data.done) < 0)
    np.testing.assert_array_equal(buf.data.obs[9:], 0.0)


def test_single_episode_without_batch_axis():
    buf = ReplayBuffer.create(16, OBS)
    traj = jax.tree.map(lambda x: x[0], make_traj([4]))  # fields [T, ...]
    buf = add(buf, traj)
    assert int(buf.size) == 4
    np.testing.assert_array_equal(buf.data.reward[:4], np.arange(4))


def test_wrap_around_keeps_the_newest_in_ring_order():
    cap = 10
    buf = ReplayBuffer.create(cap, OBS)
    total = 0
    for lengths in ([4, 3], [2, 5], [6, 0]):  # 7 + 7 + 6 = 20 real steps through a 10-row ring
        buf = add(buf, make_traj(lengths, start_id=total))
        total += sum(lengths)
    assert int(buf.size) == cap and int(buf.insert) == total % cap
    # Row r holds the newest id written at r: ids total-cap..total-1 sit at (id % cap).
    expected = np.empty(cap)
    for i in range(total - cap, total):
        expected[i % cap] = i
    np.testing.assert_array_equal(buf.data.reward, expected)
    np.testing.assert_array_equal(buf.data.obs[:, 2], expected)


def test_one_insert_larger_than_capacity_keeps_the_last_rows():
    cap = 10
    buf = ReplayBuffer.create(cap, OBS)
    buf = add(buf, make_traj([2]))  # ids 0, 1; insert = 2
    buf = add(buf, make_traj([7, 8], start_id=2))  # 15 more: ids 2..16
    assert int(buf.size) == cap and int(buf.insert) == 17 % cap
    expected = np.empty(cap)
    for i in range(7, 17):
        expected[i % cap] = i
    np.testing.assert_array_equal(buf.data.reward, expected)


def test_sample_uniform_over_filled_part_only():
    buf = add(ReplayBuffer.create(16, OBS), make_traj([5]))
    batch = jax.jit(buffers.sample, static_argnums=2)(buf, jax.random.key(0), 2000)
    r = np.asarray(batch.reward)
    assert batch.obs.shape == (2000, OBS)
    assert set(np.unique(r)) == set(range(5))  # every filled row, nothing else
    assert np.all(np.bincount(r.astype(int)) > 300)  # ~400 each


def _filled(cap, n, tag):
    """A buffer holding n rows whose reward is `tag`."""
    traj = make_traj([min(n, H), max(n - H, 0)])
    traj = traj.replace(reward=jnp.full_like(traj.reward, tag))
    return add(ReplayBuffer.create(cap, OBS), traj)


# The fraction is traced here (one compile for every value); static use is covered below.
balanced = jax.jit(buffers.sample_balanced_tagged, static_argnums=3)


def test_balanced_fraction_is_exact():
    demo, roll = _filled(16, 6, tag=1.0), _filled(16, 14, tag=2.0)
    for fraction in (0.5, 0.25, 0.3, 1.0, 0.0):
        batch, is_demo = balanced(demo, roll, jax.random.key(1), 256, fraction)
        n_demo = round(256 * fraction)
        assert batch.reward.shape == (256,)
        assert int(np.sum(np.asarray(batch.reward) == 1.0)) == n_demo
        assert int(np.sum(np.asarray(batch.reward) == 2.0)) == 256 - n_demo
        np.testing.assert_array_equal(np.asarray(is_demo), np.asarray(batch.reward) == 1.0)
    # Static fraction, through the untagged entry point.
    batch = jax.jit(buffers.sample_balanced, static_argnums=(3, 4))(demo, roll, jax.random.key(1), 256, 0.25)
    assert int(np.sum(np.asarray(batch.reward) == 1.0)) == 64


def test_empty_rollout_gives_all_demo_and_vice_versa():
    demo, roll = _filled(16, 6, tag=1.0), _filled(16, 14, tag=2.0)
    empty = ReplayBuffer.create(16, OBS)
    batch, _ = balanced(demo, empty, jax.random.key(2), 256, 0.5)
    np.testing.assert_array_equal(batch.reward, 1.0)
    batch, _ = balanced(empty, roll, jax.random.key(2), 256, 0.5)
    np.testing.assert_array_equal(batch.reward, 2.0)


def test_traced_fraction_and_sample_many():
    demo, roll = _filled(16, 6, tag=1.0), _filled(16, 14, tag=2.0)
    f = jax.jit(buffers.sample_many, static_argnums=(3, 5))
    many = f(demo, roll, jax.random.key(3), 64, jnp.float32(0.25), 5)
    assert many.obs.shape == (5, 64, OBS) and many.reward.shape == (5, 64)
    np.testing.assert_array_equal(np.sum(np.asarray(many.reward) == 1.0, axis=1), 16)
    # The 5 batches are independent draws, not copies.
    assert len({tuple(np.asarray(many.obs[i, :16, 0])) for i in range(5)}) > 1


def test_vmap_over_three_buffers():
    bufs = jax.vmap(lambda _: ReplayBuffer.create(8, OBS))(jnp.arange(3))
    assert bufs.capacity == 8 and bufs.data.obs.shape == (3, 8, OBS)
    # Run i gets episodes of lengths [i + 2, 3] padded to H; ids start at 100 * i.
    trajs = [make_traj([i + 2, 3], start_id=100 * i) for i in range(3)]
    stacked = jax.tree.map(lambda *x: jnp.stack(x), *trajs)
    vadd = jax.jit(jax.vmap(buffers.add_trajectories))
    bufs = vadd(vadd(bufs, stacked), stacked)  # the second insert wraps every run
    np.testing.assert_array_equal(bufs.size, [8, 8, 8])
    np.testing.assert_array_equal(bufs.insert, [10 % 8, 12 % 8, 14 % 8])
    for i in range(3):
        n = i + 5  # real steps per insert
        ids = list(range(100 * i, 100 * i + n)) * 2  # the same ids inserted twice
        expected = np.empty(8)
        for w, v in enumerate(ids):
            expected[w % 8] = v
        np.testing.assert_array_equal(bufs.data.reward[i], expected)
    keys = jax.random.split(jax.random.key(4), 3)
    batch = jax.jit(jax.vmap(buffers.sample_balanced, in_axes=(0, 0, 0, None, None)), static_argnums=(3, 4))(
        bufs, bufs, keys, 32, 0.5
    )
    assert batch.obs.shape == (3, 32, OBS)
    for i in range(3):  # every run samples only its own data
        r = np.asarray(batch.reward[i])
        assert np.all((r >= 100 * i) & (r < 100 * i + 10))


def test_jit_does_not_recompile_across_calls():
    traces = {"add": 0, "sample": 0}

    def add_fn(buf, traj):
        traces["add"] += 1
        return buffers.add_trajectories(buf, traj)

    def sample_fn(demo, roll, key):
        traces["sample"] += 1
        return buffers.sample_balanced(demo, roll, key, 64, 0.5)

    add_j, sample_j = jax.jit(add_fn), jax.jit(sample_fn)
    demo = add_j(ReplayBuffer.create(16, OBS), make_traj([3, 4]))
    roll = ReplayBuffer.create(16, OBS)
    key = jax.random.key(5)
    for i in range(4):  # different real lengths and fill states, same shapes
        key, k1, k2 = jax.random.split(key, 3)
        roll = add_j(roll, make_traj([i + 1, 6 - i], start_id=10 * i))
        batch = sample_j(demo, roll, k2)
        jax.block_until_ready(batch)
    assert traces == {"add": 1, "sample": 1}
    assert isinstance(batch, Transitions)


def test_shape_mismatch_is_a_clear_error():
    buf = ReplayBuffer.create(8, OBS + 1)
    with pytest.raises(ValueError, match="obs"):
        buffers.add_trajectories(buf, make_traj([2]))
