"""ReachWithObstacleV0/V1: move the end effector behind a wall (V1: and past a column).

Observation (10): ``[0:3]`` EE position, ``[3:6]`` EE velocity, ``[6]`` time feature 1 - t/T,
``[7:10]`` goal. Start vector (3): EE position. Touching: any hand box (palm, fingers) overlaps
an obstacle box. The scripted demonstrator steers the hand along its shortest path around the
obstacles (``oracle.reach_action``).
"""

from __future__ import annotations

import jax.numpy as jnp

from envs import oracle
from envs.base import ObstacleEnv


class ReachWithObstacle(ObstacleEnv):
    start_size = 3
    time_index = 6
    _obs_size = 10
    ee_slice = slice(0, 3)
    # The pace of the authors' human pools (ReachV0 54.1 steps a demo; this one's 52.1), its noise
    # 0.4 of it (a slow hand also wobbles less in metres: at a fixed level a slow demo wandered
    # into the obstacles).
    human_speed = 0.12
    human_noise_share = 0.4
    curriculum_radius = 0.10  # the prototype's disk radius around the EE
    oracle_action = oracle.reach_action

    def qpos_from_start(self, start):
        return start

    def start_of(self, qpos):
        return qpos[:3]

    def _obs(self, pipeline_state, steps):
        return jnp.concatenate(
            [pipeline_state.qpos[:3], pipeline_state.qvel[:3], self._time_feature(steps), self.goal]
        )

    def _touching(self, pipeline_state, margin=0.0):
        return self.hand_touches(pipeline_state.qpos[:3], margin)

    def is_valid_start(self, start):
        ee = start[:3]
        in_z = (ee[2] >= self.ee_low[2]) & (ee[2] <= self.ee_high[2])
        return self.in_start_area(ee[:2]) & in_z & ~self.hand_touches(ee, self.spec.start_margin)

    def start_line(self, y):
        return jnp.stack([jnp.asarray(self.spec.start_x), y, jnp.asarray(self.spec.start_z)]).astype(jnp.float32)

    def area_start(self, xy, key):
        """The EE at the start line's height."""
        del key
        return jnp.concatenate([xy, jnp.array([self.spec.start_z])])
