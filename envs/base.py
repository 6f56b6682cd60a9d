"""Shared machinery of the obstacle tasks: a Brax ``PipelineEnv`` on the MJX backend, and what a
kind of task (an env class: ``envs/reach.py``, ``envs/push.py``) defines.

What a kind adds: how a *start* maps to joint positions, what the achieved position is, the
observation, which geometry counts as touching an obstacle, valid starts, its scripted
demonstrator's controller and pace, and the answers the methods and tools above ask of a kind
(the curriculum's disk radius and where a proposal puts the other bodies, the scene's bodies of
its own, the teacher page's view). Nothing outside a kind's class looks at which kind it is.

A *start* is a flat vector that fixes an initial state: Reach ``(ee_x, ee_y, ee_z)``; Push
``(cube_x, cube_y, cube_z, ee_x, ee_y, ee_z)``. Its first three entries are always the position
that must reach the goal (EE for Reach, cube for Push), so curricula, queries and demo-pool
look-ups work on ``start[..., :3]`` for every task. ``state_of`` reads the same vector back
from a running episode, so any state along a demonstration can be restarted.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import PipelineEnv, State
from brax.io import mjcf

from envs import geometry
from envs.scene import HAND_GEOMS, build_model
from envs.task_spec import TaskSpec


class ObstacleEnv(PipelineEnv):
    """Base class of the kinds; see ``envs/reach.py`` and ``envs/push.py`` for observation layouts."""

    start_size: int
    sim = "mjx"  # what steps the task (``envs/point.py``'s point hand: "point")
    # The scripted demonstrator's human-like pace (its action cap) and noise (a share of the
    # pace): ``oracle.human_like``.
    human_speed: float
    human_noise_share: float
    curriculum_radius: float  # the curriculum's default disk radius (m) around the key position
    angle_obs = slice(0, 0)  # the observation's angles, bounded by +-pi (``envs/gym_wrapper.py``)

    def __init__(self, spec: TaskSpec):
        self.spec = spec
        self.mj_model = build_model(spec, self.add_bodies)
        super().__init__(mjcf.load_model(self.mj_model), backend="mjx", n_frames=spec.substeps)
        self._task_arrays()

    def _task_arrays(self) -> None:
        """The task's geometry as arrays: the hand boxes (from ``self.mj_model``), obstacles, goal
        and the hand's workspace box. (Also ``envs.point.PointReach``'s, which has no MJX system.)"""
        spec, m = self.spec, self.mj_model
        hand = [m.geom(name) for name in HAND_GEOMS]
        # Axis-aligned bounding boxes of the hand geoms relative to the EE (the hand body frame;
        # the hand never rotates), from MuJoCo's own per-geom AABBs, so any geom type works.
        self.hand_offsets = jnp.asarray(np.stack([g.pos + m.geom_aabb[g.id, :3] for g in hand]), dtype=jnp.float32)
        self.hand_halves = jnp.asarray(np.stack([m.geom_aabb[g.id, 3:] for g in hand]), dtype=jnp.float32)
        self.obstacle_centers = jnp.asarray([b.center for b in spec.obstacles], dtype=jnp.float32).reshape(-1, 3)
        self.obstacle_halves = jnp.asarray([b.half for b in spec.obstacles], dtype=jnp.float32).reshape(-1, 3)
        self.goal = jnp.asarray(spec.goal, dtype=jnp.float32)
        self.ee_low = jnp.asarray(spec.ee_low, dtype=jnp.float32)
        self.ee_high = jnp.asarray(spec.ee_high, dtype=jnp.float32)

    # ----- task-specific hooks -------------------------------------------------------------
    def add_bodies(self, world) -> None:
        """Adds the kind's own bodies (Push: the cube) to the scene's ``MjSpec`` world body."""

    def qpos_from_start(self, start: jax.Array) -> jax.Array:
        raise NotImplementedError

    def start_of(self, qpos: jax.Array) -> jax.Array:
        """The start vector of joint positions ``qpos`` (traced or host arrays)."""
        raise NotImplementedError

    def state_of(self, pipeline_state) -> jax.Array:
        """The start vector of the current physical state (positions only)."""
        return self.start_of(pipeline_state.qpos)

    def _obs(self, pipeline_state, steps: jax.Array) -> jax.Array:
        raise NotImplementedError

    def _touching(self, pipeline_state, margin: float = 0.0) -> jax.Array:
        raise NotImplementedError

    def is_valid_start(self, start: jax.Array) -> jax.Array:
        """Inside the start area and clear of every obstacle by ``spec.start_margin``."""
        raise NotImplementedError

    def start_line(self, y: jax.Array) -> jax.Array:
        """The start on the task's own start line at lateral offset ``y``."""
        raise NotImplementedError

    def area_start(self, xy: jax.Array, key: jax.Array) -> jax.Array:
        """The start of ``uniform_start`` whose key position's xy is ``xy``, the rest drawn with ``key``."""
        raise NotImplementedError

    def oracle_action(self, env_state) -> tuple[jax.Array, jax.Array]:
        """The scripted demonstrator's action toward the goal, before its pace and noise
        (``envs/oracle.py``), and the moving object's clearance to the nearest obstacle."""
        raise NotImplementedError

    # ----- what methods and tools ask of a kind (these defaults: the hand is the only body) ----
    def with_key_position(self, start: jax.Array, xy: jax.Array, angle: jax.Array | float = 0.0) -> jax.Array:
        """``start`` with its key position moved to ``xy`` (a curriculum's proposal; ``angle``: how
        far about z the proposal turned around the goal), the rest of the start kept."""
        del angle
        return start.at[:2].set(xy)

    def place_hand(self, start: jax.Array, rule: str, valid: Callable[[jax.Array], jax.Array]) -> jax.Array:
        """The hand of a curriculum's proposal ``start`` placed by ``rule``
        (``curriculum.push_hand``), ``valid`` the curriculum's test of a start: a kind whose only
        body is the hand leaves it where ``with_key_position`` put it."""
        del rule, valid
        return start

    def chosen_start(self, start: np.ndarray) -> np.ndarray:
        """A start a person chose on the teacher's page, as the task holds it (host arrays)."""
        return start

    @property
    def start_parts(self) -> dict[str, int]:
        """Where each body the teacher's page draws begins in the start vector (its xyz)."""
        return {"hand": self.ee_slice.start}

    def page_view(self, qpos: np.ndarray) -> dict[str, list[float]]:
        """The poses the teacher's page draws in one frame, from the joint positions (host arrays)."""
        return {"ee": qpos[:3].round(4).tolist()}

    # ----- Brax Env API ---------------------------------------------------------------------
    def sample_start(self, rng: jax.Array) -> jax.Array:
        """A start from rho_0: a uniform point on the task's start line."""
        y = jax.random.uniform(rng, (), minval=-self.spec.start_half_width, maxval=self.spec.start_half_width)
        return self.start_line(y)

    def uniform_start(self, key: jax.Array) -> jax.Array:
        """A start uniform over the task's start area (not only the start line); may be invalid:
        the key position's xy over the area, the rest as the kind's ``area_start`` draws it."""
        k_xy, k_rest = jax.random.split(key)
        half = self.spec.start_area_half
        return self.area_start(jax.random.uniform(k_xy, (2,), minval=-half, maxval=half), k_rest)

    def reset(self, rng: jax.Array) -> State:
        return self.reset_to(rng, self.sample_start(rng))

    def reset_to(self, rng: jax.Array, start: jax.Array) -> State:
        """Starts an episode exactly at ``start`` (at rest). ``rng`` is kept for API symmetry."""
        del rng
        start = jnp.asarray(start, dtype=jnp.float32)
        qpos = self.qpos_from_start(start)
        ps = self.pipeline_init(qpos, jnp.zeros(self.mj_model.nv), ctrl=start[self.ee_slice])
        zero = jnp.zeros(())
        metrics = {"success": zero, "touched": zero, "truncated": zero}
        info = {"steps": zero, "truncation": zero, "achieved": self._achieved(ps)}
        return State(ps, self._obs(ps, zero), zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        """EE target = clip(ee + action_scale * clip(action, -1, 1)) inside the workspace box."""
        spec = self.spec
        ps0 = state.pipeline_state
        ee = ps0.qpos[:3]
        target = jnp.clip(ee + spec.action_scale * jnp.clip(action, -1.0, 1.0), self.ee_low, self.ee_high)
        ps = self.pipeline_step(ps0, target)
        steps = state.info["steps"] + 1
        achieved = self._achieved(ps)
        success = jnp.linalg.norm(achieved - self.goal) < spec.success_radius
        touched = self._touching(ps)
        timeout = steps >= spec.horizon
        reward = jnp.where(touched, spec.reward_touch, jnp.where(success, spec.reward_success, spec.reward_step))
        reward = reward.astype(jnp.float32)  # python-scalar branches would make it weak-typed: a recompile
        done = touched | success | timeout
        truncated = timeout & ~touched & ~success

        def as_f(b):
            return b.astype(jnp.float32)

        metrics = {"success": as_f(success & ~touched), "touched": as_f(touched), "truncated": as_f(truncated)}
        info = {"steps": steps, "truncation": as_f(truncated), "achieved": achieved}
        return state.replace(
            pipeline_state=ps, obs=self._obs(ps, steps), reward=reward, done=as_f(done), metrics=metrics, info=info
        )

    # ----- helpers ------------------------------------------------------------------------
    ee_slice = slice(0, 3)

    def _achieved(self, pipeline_state) -> jax.Array:
        return self.state_of(pipeline_state)[:3]

    def _time_feature(self, steps: jax.Array) -> jax.Array:
        return (1.0 - steps / self.spec.horizon)[None]

    def hand_touches(self, ee: jax.Array, margin: float = 0.0) -> jax.Array:
        """True where any hand box overlaps any obstacle (grown by ``margin``)."""
        centers = ee[None, :] + self.hand_offsets
        hits = jax.vmap(
            lambda c, h: geometry.aabb_overlap(c[None], h[None], self.obstacle_centers, self.obstacle_halves, margin)
        )(centers, self.hand_halves)
        return jnp.any(hits)

    def in_start_area(self, xy: jax.Array) -> jax.Array:
        return jnp.all(jnp.abs(xy) <= self.spec.start_area_half)

    @property
    def observation_size(self) -> int:
        return self._obs_size

    @property
    def action_size(self) -> int:
        return 3
