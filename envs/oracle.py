"""Scripted demonstrators (the "oracle") for every task, in pure JAX: the paper's human expert's stand-in.

Each control step it re-plans the shortest planar path of the moving object (hand for Reach, cube
for Push) around the obstacles and steers toward its first waypoint, so it is closed-loop: noise,
drift and an imperfect push are corrected on the next step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from envs.base import ObstacleEnv
from envs.geometry import shortest_path_next
from envs.rollout import run_episode
from envs.trajectory import Trajectory

NOISE_CORRELATION = 0.8  # AR(1) coefficient per control step (0.04 s)
# The "human-like" pace and noise of demo pools are the task kind's (``human_speed``,
# ``human_noise_share``: envs/reach.py, envs/push.py): the pace (action cap) matched to the lengths
# of the human pools of the authors' code (its joystick moves at most 1 cm a step an axis;
# `python -m bench demo_pace`, docs/results/demonstrator.md, measures pools per pace), the noise a
# share of the pace (a hand moving a joystick slowly also wobbles less in metres).
NOISE_AXES = np.array([1.0, 1.0, 0.0], np.float32)  # people steer in the table plane; height stays deliberate
# (numpy, like every module-level constant here: importing envs starts no JAX backend)
NOISE_FADE = (0.01, 0.04)  # noise is 0 at this clearance (m) from an obstacle and full beyond
# Planning margins (m), (corner, edge): corners are placed `corner` outside the grown obstacle,
# and edges between corners must clear it by `edge`. The pushed cube drifts and turns more than
# the hand does, so it keeps wider berths (this also closes gaps it cannot be pushed through
# reliably, such as the slot between PushWithObstacleV1's bars).
HAND_MARGINS = (0.025, 0.008)
CUBE_MARGINS = (0.045, 0.015)
SKIP_RADIUS = 0.02
# Push choreography (EE heights; the EE is 1 cm above the fingertips' bottom).
PUSH_Z = 0.015  # fingertips 5 mm above the table: the push acts low on the cube (0-0.04), so it does not tip
TRANSIT_Z = 0.075  # fingertips 2.5 cm above the cube's top
PUSH_LEAD = 0.03  # how far ahead of the pre-push pose the push target is (sets push speed)
PUSH_GAP = 0.01  # clearance between fingers and cube in the pre-push pose
PUSH_SPEED = 0.7  # action cap while pushing: a fast hit sends the cube sliding away
REPULSION_RANGE = 0.05  # clearance (m) below which the cube is steered away from an obstacle
REPULSION_GAIN = 1.5
RETREAT = 0.02  # how far the hand backs away from the cube while lifting
ORBIT_STEP = 0.5  # rad a step the low hand circles the cube by (TaskSpec.push_orbit)


def toward(env: ObstacleEnv, target: jax.Array, ee: jax.Array) -> jax.Array:
    """Action that moves the EE straight toward ``target``, at most one full step."""
    delta = (target - ee) / env.spec.action_scale
    return delta / jnp.maximum(1.0, jnp.max(jnp.abs(delta)))


def plan(env: ObstacleEnv, pos_xy: jax.Array, footprint_half: jax.Array, margins) -> tuple[jax.Array, jax.Array]:
    """Next waypoint of the moving footprint (``geometry.shortest_path_next``), and its clearance
    to the nearest obstacle. A kind of task names its controller (``oracle_action``:
    ``reach_action``, ``push_action`` here), built from this and ``toward``."""
    rect_c = env.obstacle_centers[:, :2]
    rect_h = env.obstacle_halves[:, :2] + footprint_half
    wp, _ = shortest_path_next(pos_xy, env.goal[:2], rect_c, rect_h, *margins, SKIP_RADIUS)
    outside = jnp.maximum(jnp.abs(pos_xy - rect_c) - rect_h, 0.0)
    clearance = jnp.min(jnp.linalg.norm(outside, axis=-1), initial=jnp.inf)
    return wp, clearance


def _hand_footprint(env: ObstacleEnv) -> jax.Array:
    """Half-extent in xy of the whole hand around the EE."""
    return jnp.max(jnp.abs(env.hand_offsets[:, :2]) + env.hand_halves[:, :2], axis=0)


def reach_action(env: ObstacleEnv, env_state) -> tuple[jax.Array, jax.Array]:
    ee = env.state_of(env_state.pipeline_state)[:3]
    wp, clearance = plan(env, ee[:2], _hand_footprint(env), HAND_MARGINS)
    return toward(env, jnp.concatenate([wp, env.goal[2:3]]), ee), clearance


def _repulsion(env: ObstacleEnv, pos_xy: jax.Array, footprint_half: jax.Array) -> jax.Array:
    """Unit-free push away from obstacles closer than REPULSION_RANGE (0 beyond it)."""
    rect_c = env.obstacle_centers[:, :2]
    rect_h = env.obstacle_halves[:, :2] + footprint_half
    closest = jnp.clip(pos_xy, rect_c - rect_h, rect_c + rect_h)
    away = pos_xy - closest
    dist = jnp.linalg.norm(away, axis=-1, keepdims=True)
    strength = jnp.clip(1.0 - dist / REPULSION_RANGE, 0.0, 1.0)
    return jnp.sum(strength * away / jnp.maximum(dist, 1e-6), axis=0)


def _circling(env: ObstacleEnv, cube_xy, rel, back, fingers_half) -> tuple[jax.Array, jax.Array]:
    """The turn (rad) about the cube from the hand's bearing ``rel`` to ``back``, and the next EE
    target of a low hand circling the cube toward it, at most ORBIT_STEP along."""
    bearing = rel / jnp.maximum(jnp.linalg.norm(rel), 1e-6)
    turn = jnp.arctan2(bearing[0] * back[1] - bearing[1] * back[0], jnp.dot(bearing, back))
    # Clear of the cube at any yaw, whichever side of the hand faces it; a hand nearer than that
    # backs straight away first, so that circling does not sweep the cube along.
    radius = env.spec.cube_half * jnp.sqrt(2.0) + jnp.max(fingers_half) + PUSH_GAP
    step = jnp.where(jnp.linalg.norm(rel) > radius - PUSH_GAP, jnp.clip(turn, -ORBIT_STEP, ORBIT_STEP), 0.0)
    c, s = jnp.cos(step), jnp.sin(step)
    heading = jnp.array([c * bearing[0] - s * bearing[1], s * bearing[0] + c * bearing[1]])
    return turn, jnp.concatenate([cube_xy + radius * heading, jnp.array([PUSH_Z])])


def push_action(env: ObstacleEnv, env_state) -> tuple[jax.Array, jax.Array]:
    s = env.state_of(env_state.pipeline_state)
    cube, ee = s[:3], s[3:6]
    half = env.spec.cube_half
    # Plan for the cube at any yaw: its footprint is at most half * sqrt(2).
    wp, clearance = plan(env, cube[:2], jnp.full(2, half * jnp.sqrt(2.0)), CUBE_MARGINS)
    d = wp - cube[:2]
    d = d / jnp.maximum(jnp.linalg.norm(d), 1e-6)
    # Pushes drift sideways (a single finger meets the cube when pushing along y); steer the
    # cube away from any obstacle it has drifted close to.
    d = d + REPULSION_GAIN * _repulsion(env, cube[:2], half * jnp.sqrt(2.0))
    d = d / jnp.maximum(jnp.linalg.norm(d), 1e-6)
    perp = jnp.array([-d[1], d[0]])
    fingers_half = jnp.max(jnp.abs(env.hand_offsets[1:, :2]) + env.hand_halves[1:, :2], axis=0)
    # The cube's bounding radius (any yaw) keeps the descending hand from landing on a corner.
    support = half * jnp.sqrt(2.0) + jnp.dot(fingers_half, jnp.abs(d))
    offset = support + PUSH_GAP
    pre_push = cube[:2] - d * offset
    rel = ee[:2] - cube[:2]
    along, lateral = jnp.dot(rel, d), jnp.dot(rel, perp)
    low = ee[2] < PUSH_Z + 0.015
    aligned = low & (jnp.abs(lateral) < 0.02) & (along < -half) & (along > -(offset + 0.02))
    # Aim PUSH_LEAD ahead of the touching pose on the line through the cube's centre: this both
    # pushes and corrects any lateral offset.
    contact = half + jnp.dot(fingers_half, jnp.abs(d))
    push_target = jnp.concatenate([cube[:2] + d * (PUSH_LEAD - contact), jnp.array([PUSH_Z])])

    # Re-positioning: lift clear of the cube, travel above it, descend behind it (a task with
    # push_orbit circles it low instead, for turns up to that).
    xy_err = jnp.linalg.norm(ee[:2] - pre_push)
    high = ee[2] > TRANSIT_Z - 0.01
    descend = jnp.concatenate([pre_push, jnp.array([PUSH_Z])])
    # Lift while backing away from the cube, so that friction does not drag it along.
    away = rel / jnp.maximum(jnp.linalg.norm(rel), 1e-6)
    lift = jnp.concatenate([ee[:2] + RETREAT * away, jnp.array([TRANSIT_Z])])
    travel = jnp.concatenate([pre_push, jnp.array([TRANSIT_Z])])
    reposition = jnp.where(xy_err < 0.008, descend, jnp.where(high, travel, lift))
    if env.spec.push_orbit:  # static: a task without it re-positions only over the cube
        turn, circle = _circling(env, cube[:2], rel, -d, fingers_half)
        orbit = jnp.where(jnp.abs(turn) > ORBIT_STEP, circle, descend)
        reposition = jnp.where(low & (jnp.abs(turn) < env.spec.push_orbit), orbit, reposition)
    target = jnp.where(aligned, push_target, reposition)
    action = toward(env, target, ee)
    return jnp.where(aligned, PUSH_SPEED * action, action), clearance


def human_like(env: ObstacleEnv, noise: float | None = None, speed: float | None = None) -> tuple[float, float]:
    """(noise, speed): the pace defaults to the task kind's human-like one, the noise to its
    human-like share of the pace."""
    speed = env.human_speed if speed is None else speed
    return (env.human_noise_share * speed if noise is None else noise, speed)


def make_policy(env: ObstacleEnv, noise: float | jax.Array = 0.0, speed: float | jax.Array = 1.0):
    """The oracle as a ``rollout.Policy`` (the kind's ``oracle_action`` at a pace, with noise);
    its carry is the AR(1) noise state (3,).

    ``noise`` makes it human-like: an AR(1) (temporally correlated, like a hand on a joystick)
    perturbation of the action with standard deviation ``noise`` in action units, faded out within
    a few centimetres of an obstacle (people slow down and take care there). ``speed`` caps the
    action: the demonstrator's pace (it also sets how many steps a demo takes, hence how many
    stages a base-demo curriculum has). The pool keeps only successful demos, but the oracle is
    meant to succeed with noise too (tests pin >= 98 %)."""
    rho = NOISE_CORRELATION
    lo, hi = NOISE_FADE

    def policy(noise_state, env_state, key):
        noise_state = rho * noise_state + jnp.sqrt(1 - rho**2) * noise * jax.random.normal(key, (3,))
        action, clearance = env.oracle_action(env_state)
        fade = jnp.clip((clearance - lo) / (hi - lo), 0.0, 1.0)
        return jnp.clip(speed * action + fade * NOISE_AXES * noise_state, -1.0, 1.0), noise_state

    return policy


def demonstrate(
    env: ObstacleEnv, start: jax.Array, key: jax.Array, noise: float | jax.Array = 0.0, speed: float | jax.Array = 1.0
) -> Trajectory:
    """One oracle demonstration from ``start`` (vmap over starts/keys for a batch)."""
    init_key, run_key = jax.random.split(key)
    noise0 = noise * jax.random.normal(init_key, (3,))
    return run_episode(env, make_policy(env, noise, speed), noise0, start, run_key)
