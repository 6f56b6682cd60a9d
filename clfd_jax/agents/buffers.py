"""Fixed-capacity replay buffers on device: pure functions over a ``flax.struct`` pytree.

A buffer's capacity is the static length of its arrays and its fill state two int32 scalars, so a
stack of buffers (one per run) is the same pytree with a leading axis: every function is jittable
and vmappable. Our own, not flashbax's or Brax's ``UniformSamplingQueue``: episodes arrive padded
to the horizon and only their real steps may enter, a data-dependent count; both libraries insert
fixed-size batches with no mask (and Brax's keeps a Python counter on the buffer object, wrong
under ``vmap``). The masked insert scatters valid rows to ``(insert + exclusive cumsum of the
mask) % capacity`` and invalid rows to index ``capacity``, dropped (``mode="drop"``).

The ring fills from index 0, so ``[0, size)`` is filled (sampled uniformly, with replacement);
an empty buffer samples row 0, so one of ``sample_balanced``'s two must be non-empty (the trainer
seeds D first); an insert of more valid steps than the capacity keeps the last ``capacity``.
"""

from __future__ import annotations

from typing import Protocol

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class Transitions:
    """A batch of transitions; any leading axes. ``done`` is the terminal flag (1.0 = no
    bootstrapping), not the time limit."""

    obs: jax.Array  # [..., obs_size]
    action: jax.Array  # [..., action_size]
    reward: jax.Array  # [...]
    next_obs: jax.Array  # [..., obs_size]
    done: jax.Array  # [...] float


@struct.dataclass
class ReplayBuffer:
    """A ring buffer of transitions; ``data`` has a leading capacity axis."""

    data: Transitions
    insert: jax.Array  # () int32, the next write index
    size: jax.Array  # () int32, the number of filled rows, <= capacity

    @classmethod
    def create(cls, capacity: int, obs_size: int, action_size: int = 3, dtype=jnp.float32) -> "ReplayBuffer":
        """An empty buffer of ``capacity`` rows (all static)."""
        if capacity < 1 or obs_size < 1 or action_size < 1:
            raise ValueError(
                f"capacity, obs_size and action_size must be >= 1, got {capacity}, {obs_size}, {action_size}"
            )
        data = Transitions(
            obs=jnp.zeros((capacity, obs_size), dtype),
            action=jnp.zeros((capacity, action_size), dtype),
            reward=jnp.zeros((capacity,), dtype),
            next_obs=jnp.zeros((capacity, obs_size), dtype),
            done=jnp.zeros((capacity,), dtype),
        )
        return cls(data=data, insert=jnp.zeros((), jnp.int32), size=jnp.zeros((), jnp.int32))

    @property
    def capacity(self) -> int:
        """Rows per buffer (static; ignores leading vmap axes of a stacked buffer)."""
        return self.data.reward.shape[-1]


class _Steps(Protocol):
    """What ``add_trajectories`` reads: ``envs.trajectory.Trajectory`` or anything alike."""

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    done: jax.Array
    valid: jax.Array


def add_transitions(buffer: ReplayBuffer, steps: Transitions, valid: jax.Array) -> ReplayBuffer:
    """Writes the rows of ``steps`` (leading axes = ``valid.shape``) where ``valid`` is True,
    in row-major order, at the buffer's write index, wrapping around."""
    capacity = buffer.capacity
    lead = valid.shape
    m = 1
    for d in lead:
        m *= d
    obs_size = buffer.data.obs.shape[-1]
    action_size = buffer.data.action.shape[-1]
    if steps.obs.shape != (*lead, obs_size) or steps.next_obs.shape != (*lead, obs_size):
        raise ValueError(f"obs/next_obs must have shape {(*lead, obs_size)}, "
                         f"got {steps.obs.shape}, {steps.next_obs.shape}")
    if steps.action.shape != (*lead, action_size):
        raise ValueError(f"action must have shape {(*lead, action_size)}, got {steps.action.shape}")
    if steps.reward.shape != lead or steps.done.shape != lead:
        raise ValueError(f"reward/done must have shape {lead}, got {steps.reward.shape}, {steps.done.shape}")

    flat = jax.tree.map(lambda x: x.reshape(m, *x.shape[len(lead):]), steps)
    valid = valid.reshape(m).astype(bool)
    v = valid.astype(jnp.int32)
    pos = jnp.cumsum(v) - v  # exclusive prefix count: the k-th valid row gets k
    count = jnp.sum(v)
    # Of more than `capacity` valid rows only the last `capacity` survive; dropping the older
    # ones here keeps the scatter's indices unique (duplicate-index order is unspecified).
    keep = valid & (pos >= count - capacity)
    idx = jnp.where(keep, (buffer.insert + pos) % capacity, capacity)  # `capacity` = dropped
    data = jax.tree.map(
        lambda buf, x: buf.at[idx].set(x.astype(buf.dtype), mode="drop"), buffer.data, flat
    )
    return ReplayBuffer(
        data=data,
        insert=((buffer.insert + count) % capacity).astype(jnp.int32),
        size=jnp.minimum(buffer.size + count, capacity).astype(jnp.int32),
    )


def add_trajectories(buffer: ReplayBuffer, traj: _Steps) -> ReplayBuffer:
    """Writes the valid steps of padded episodes (fields [N, T, ...] or [T, ...]) in episode
    order, then time order; padding (``valid == False``) never enters the buffer."""
    steps = Transitions(obs=traj.obs, action=traj.action, reward=traj.reward, next_obs=traj.next_obs, done=traj.done)
    return add_transitions(buffer, steps, traj.valid)


def _gather(buffer: ReplayBuffer, idx: jax.Array) -> Transitions:
    return jax.tree.map(lambda x: jnp.take(x, idx, axis=0), buffer.data)


def sample(buffer: ReplayBuffer, key: jax.Array, n: int) -> Transitions:
    """``n`` (static) rows drawn uniformly, with replacement, from the filled part."""
    idx = jax.random.randint(key, (n,), 0, jnp.maximum(buffer.size, 1))
    return _gather(buffer, idx)


def sample_balanced_tagged(
    demo: ReplayBuffer, rollout: ReplayBuffer, key: jax.Array, batch_size: int, demo_fraction: float | jax.Array
) -> tuple[Transitions, jax.Array]:
    """``sample_balanced`` plus a [batch_size] bool mask of the rows that came from ``demo``
    (e.g. for a behaviour-cloning term on demo rows only)."""
    n_demo = jnp.round(batch_size * jnp.asarray(demo_fraction, jnp.float32)).astype(jnp.int32)
    n_demo = jnp.clip(n_demo, 0, batch_size)
    n_demo = jnp.where(rollout.size == 0, batch_size, jnp.where(demo.size == 0, 0, n_demo))
    is_demo = jnp.arange(batch_size) < n_demo
    k_demo, k_roll = jax.random.split(key)
    # Draw a full batch from each and select per row: fixed shapes whatever the split, and the
    # split may be a traced value (a swept knob) without recompiling.
    from_demo = sample(demo, k_demo, batch_size)
    from_roll = sample(rollout, k_roll, batch_size)

    def pick(a, b):
        return jnp.where(is_demo.reshape((batch_size,) + (1,) * (a.ndim - 1)), a, b)

    return jax.tree.map(pick, from_demo, from_roll), is_demo


def sample_balanced(
    demo: ReplayBuffer, rollout: ReplayBuffer, key: jax.Array, batch_size: int, demo_fraction: float | jax.Array
) -> Transitions:
    """A [batch_size] batch with ``round(batch_size * demo_fraction)`` rows from ``demo`` (first)
    and the rest from ``rollout``; all rows from ``demo`` while ``rollout`` is empty and all
    from ``rollout`` while ``demo`` is empty. ``batch_size`` is static; ``demo_fraction`` may be
    a Python float or a traced scalar."""
    return sample_balanced_tagged(demo, rollout, key, batch_size, demo_fraction)[0]


def sample_many(
    demo: ReplayBuffer, rollout: ReplayBuffer, key: jax.Array, batch_size: int, demo_fraction: float | jax.Array,
    num: int,
) -> Transitions:
    """``num`` independent balanced batches, [num, batch_size, ...]: the xs of a ``lax.scan``
    over ``num`` gradient updates (update-to-data ratio)."""
    keys = jax.random.split(key, num)
    return jax.vmap(lambda k: sample_balanced(demo, rollout, k, batch_size, demo_fraction))(keys)


__all__ = [
    "ReplayBuffer",
    "Transitions",
    "add_trajectories",
    "add_transitions",
    "sample",
    "sample_balanced",
    "sample_balanced_tagged",
    "sample_many",
]
