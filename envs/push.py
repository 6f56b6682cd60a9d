"""PushWithObstacleV0/V1: push a 4 cm cube around low bars to the goal.

Observation (22): ``[0:3]`` EE position, ``[3:6]`` EE velocity, ``[6:9]`` cube position,
``[9:12]`` cube orientation (roll, pitch, yaw), ``[12:15]`` cube linear velocity, ``[15:18]``
cube angular velocity, ``[18]`` time feature 1 - t/T, ``[19:22]`` goal. Start vector (6):
cube position then EE position; the cube starts axis-aligned and at rest. Touching: the cube
(an oriented box, exact separating-axis test) overlaps an obstacle; the hand may pass through
obstacles, as in the original tasks.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from envs import geometry
from envs.base import ObstacleEnv

# numpy, not jnp: a module-level jnp array would start a JAX backend at import (on a GPU, claiming its
# memory in a parent process that only launches workers: clfd_jax.reproduce --jobs).
_IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0], np.float32)


class PushWithObstacle(ObstacleEnv):
    start_size = 6
    time_index = 18
    _obs_size = 22
    ee_slice = slice(3, 6)

    def qpos_from_start(self, start):
        # qpos layout: hand slides (3), cube free joint (pos 3, quat 4).
        return jnp.concatenate([start[3:6], start[0:3], _IDENTITY_QUAT])

    def state_of(self, pipeline_state):
        return jnp.concatenate([pipeline_state.qpos[3:6], pipeline_state.qpos[:3]])

    def _obs(self, pipeline_state, steps):
        q, v = pipeline_state.qpos, pipeline_state.qvel
        return jnp.concatenate(
            [q[:3], v[:3], q[3:6], geometry.quat_to_euler(q[6:10]), v[3:6], v[6:9], self._time_feature(steps), self.goal]
        )

    def cube_touches(self, cube_pos, cube_quat, margin=0.0):
        rot = geometry.quat_to_mat(cube_quat)
        half = jnp.full(3, self.spec.cube_half)
        hits = [
            geometry.obb_aabb_overlap(cube_pos, rot, half, c, h, margin)
            for c, h in zip(self.obstacle_centers, self.obstacle_halves)
        ]
        return jnp.any(jnp.stack(hits))

    def _touching(self, pipeline_state, margin=0.0):
        q = pipeline_state.qpos
        return self.cube_touches(q[3:6], q[6:10], margin)

    def is_valid_start(self, start):
        cube, ee = start[:3], start[3:6]
        m = self.spec.start_margin
        cube_ok = self.in_start_area(cube[:2]) & ~self.cube_touches(cube, _IDENTITY_QUAT, m)
        cube_on_table = jnp.abs(cube[2] - self.spec.cube_half) < 1e-3
        ee_in_box = jnp.all((ee >= self.ee_low) & (ee <= self.ee_high))
        half = jnp.full(3, self.spec.cube_half)
        hand_clear_of_cube = ~jnp.any(
            geometry.aabb_overlap(ee + self.hand_offsets, self.hand_halves, cube, half, m)
        )
        return cube_ok & cube_on_table & ee_in_box & hand_clear_of_cube

    def hand_clear_distance(self, direction):
        """The xy distance from the cube's centre, along the unit xy ``direction``, from which on
        the hand keeps ``is_valid_start``'s clearance from the cube (every hand box counted as
        level with the cube, as at the lowest EE height: the distance holds at any height)."""
        grown = self.hand_halves[:, :2] + self.spec.cube_half + self.spec.start_margin
        # per hand box and axis: where the box leaves the grown cube's slab for good
        leave = (grown - jnp.sign(direction) * self.hand_offsets[:, :2]) / jnp.maximum(jnp.abs(direction), 1e-6)
        return jnp.maximum(jnp.max(jnp.min(leave, axis=1)), 0.0)

    def start_line(self, y):
        s = self.spec
        cube = jnp.stack([jnp.asarray(s.start_x), y, jnp.asarray(s.cube_half)])
        return jnp.concatenate([cube, jnp.asarray(s.ee_neutral)]).astype(jnp.float32)
