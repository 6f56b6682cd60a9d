"""PushWithObstacleV0/V1: push a 4 cm cube around low bars to the goal.

Observation (22): ``[0:3]`` EE position, ``[3:6]`` EE velocity, ``[6:9]`` cube position,
``[9:12]`` cube orientation (roll, pitch, yaw), ``[12:15]`` cube linear velocity, ``[15:18]``
cube angular velocity, ``[18]`` time feature 1 - t/T, ``[19:22]`` goal. Start vector (6):
cube position then EE position; the cube starts axis-aligned and at rest. Touching: the cube
(an oriented box, exact separating-axis test) overlaps an obstacle; the hand may pass through
obstacles, as in the original tasks. The scripted demonstrator's push choreography is
``oracle.push_action``; a curriculum's proposal moves the hand with the cube and, where the rule
says, puts it behind the cube (``place_hand``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from envs import geometry, oracle
from envs.base import ObstacleEnv

# numpy, not jnp: a module-level jnp array would start a JAX backend at import (on a GPU, claiming its
# memory in a parent process that only launches workers: clfd_jax.reproduce --jobs).
_IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0], np.float32)
# A "behind" hand (``place_hand``): this much farther from the cube than the clearance
# is_valid_start needs (the hand then stands about where the oracle's pre-push pose puts it).
BEHIND_GAP = 0.005


class PushWithObstacle(ObstacleEnv):
    start_size = 6
    time_index = 18
    _obs_size = 22
    ee_slice = slice(3, 6)
    angle_obs = slice(9, 12)  # cube roll, pitch, yaw
    # The pace of the authors' human pools (PushV0 81.7 steps a demo); an attempt at it fails now
    # and then within the 120 steps (a pool keeps the successful ones, as a person repeats a
    # failed attempt), pushes further capped by oracle.PUSH_SPEED. Pushing is less forgiving of
    # noise (a perturbed push loses contact and must be re-set): 0.1 in action units at this pace.
    human_speed = 0.8
    human_noise_share = 0.125
    curriculum_radius = 0.05  # the prototype's disk radius around the cube
    oracle_action = oracle.push_action

    def add_bodies(self, world):
        spec = self.spec
        cube = world.add_body(name="cube", pos=[spec.start_x, 0.0, spec.cube_half])
        cube.add_freejoint(name="cube")
        cube.add_geom(
            name="cube", type=mujoco.mjtGeom.mjGEOM_BOX, size=[spec.cube_half] * 3, mass=spec.cube_mass,
            rgba=[0.2, 0.4, 0.9, 1.0], contype=1, conaffinity=3,
            # MuJoCo takes the larger friction of a pair: cube-table 0.5 (the table's), cube-finger
            # 0.1, so a push acts along the contact normal and does not drag the cube sideways.
            friction=[0.1, 0.005, 0.0001],
        )

    def qpos_from_start(self, start):
        # qpos layout: hand slides (3), cube free joint (pos 3, quat 4).
        return jnp.concatenate([start[3:6], start[0:3], _IDENTITY_QUAT])

    def start_of(self, qpos):
        return jnp.concatenate([qpos[3:6], qpos[:3]])

    def _obs(self, pipeline_state, steps):
        q, v = pipeline_state.qpos, pipeline_state.qvel
        return jnp.concatenate(
            [q[:3], v[:3], q[3:6], geometry.quat_to_euler(q[6:10]), v[3:6], v[6:9],
             self._time_feature(steps), self.goal]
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

    def area_start(self, xy, key):
        """The cube on the table, the EE anywhere in the area between the table and the neutral height."""
        s = self.spec
        ee = jax.random.uniform(
            key, (3,), minval=jnp.array([-s.start_area_half, -s.start_area_half, s.ee_low[2]]),
            maxval=jnp.array([s.start_area_half, s.start_area_half, s.ee_neutral[2]]),
        )
        return jnp.concatenate([xy, jnp.array([s.cube_half]), ee])

    def with_key_position(self, start, xy, angle=0.0):
        """The hand moves with the cube, its offset turned by ``angle`` about z (so it stays on the
        same side of the cube)."""
        c, s = jnp.cos(angle), jnp.sin(angle)
        dx, dy = start[3] - start[0], start[4] - start[1]
        return start.at[:2].set(xy).at[3:5].set(xy + jnp.array([c * dx - s * dy, s * dx + c * dy]))

    def hand_behind(self, start):
        """``start`` made a pre-push pose: the cube resting on the table, the hand behind it on the
        side away from the goal (along the goal-to-cube direction) at ``hand_clear_distance`` +
        BEHIND_GAP from the cube's centre, at its own height clipped into the hand's box (a demo
        state's pushed cube can be tilted up by a few mm, and a pushing hand sag below ``ee_low``)."""
        rel = start[:2] - self.goal[:2]
        away = rel / jnp.maximum(jnp.linalg.norm(rel), 1e-6)
        hand = start[:2] + (self.hand_clear_distance(away) + BEHIND_GAP) * away
        z = jnp.clip(start[5], self.ee_low[2], self.ee_high[2])
        return start.at[2].set(self.spec.cube_half).at[3:6].set(jnp.append(hand, z))

    def place_hand(self, start, rule, valid):
        """``offset`` keeps the hand where it moved with the cube, ``behind`` puts it behind the
        cube (``hand_behind``), ``centre`` keeps it where that is a valid start and puts it behind
        the cube where it is not (the centre was a pushing-contact state)."""
        if rule == "offset":
            return start
        behind = self.hand_behind(start)
        if rule == "behind":
            return behind
        return jnp.where(valid(start), start, behind)

    def chosen_start(self, start):
        """The cube rests on the table."""
        start = start.copy()
        start[2] = self.spec.cube_half
        return start

    @property
    def start_parts(self):
        return {"cube": 0, **super().start_parts}

    def page_view(self, qpos):
        return {**super().page_view(qpos), "cube": qpos[3:6].round(4).tolist(), "quat": qpos[6:10].round(4).tolist()}
