"""PointReachV0 (envs/point.py): ReachWithObstacleV0's rules on a kinematic point hand, the env the
method, trainer and sweep tests run on. Its geometry, resets and rules are Reach's; its step is
the servo target of Reach's, which the MJX hand follows with a lag (measured below)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs import oracle, sampling
from envs.point import PointReach, PointState
from envs.reach import ReachWithObstacle

POINT, REACH = "PointReachV0", "ReachWithObstacleV0"


def _run(f, start, actions):
    """One episode from ``start`` under fixed actions, through the session's jitted batch functions."""
    state = f.reset_to(jax.random.split(jax.random.PRNGKey(0), 1), jnp.asarray(start, jnp.float32)[None])
    out = []
    for a in actions:
        state = f.step(state, jnp.asarray(a, jnp.float32)[None])
        out.append(jax.tree.map(lambda x: np.asarray(x)[0], state))
    return out


def test_it_is_reach_v0_on_a_point_hand():
    """Same TaskSpec but for the name, the same geometry arrays, and a config selects it with
    ``env.task`` (a Reach task: oracle, curricula and sampling treat it so)."""
    from clfd_jax.config import load_config, paper_setting

    point, reach = envs.make(POINT), envs.make(REACH)
    assert isinstance(point, PointReach) and point.backend == "point" and point.dt == pytest.approx(reach.dt)
    assert dataclasses.replace(point.spec, name=REACH) == reach.spec and isinstance(point, ReachWithObstacle)
    for name in ("hand_offsets", "hand_halves", "obstacle_centers", "obstacle_halves", "goal", "ee_low", "ee_high"):
        np.testing.assert_array_equal(getattr(point, name), getattr(reach, name), err_msg=name)
    assert (point.observation_size, point.action_size, point.start_size, point.time_index) == (10, 3, 3, 6)
    assert load_config(None, [*paper_setting("reach_v0", "clfd"), f"env.task={POINT}"]).env.task == POINT
    with pytest.raises(ValueError, match="unknown override"):
        envs.make(POINT, sim="mjx")  # the simulator is part of the task, not an override


def test_reset_to_gives_reach_s_state(fns):
    """Observation, reward, flags, metrics and info of a reset are Reach's, value for value."""
    p, r = fns(POINT), fns(REACH)
    starts, _ = sampling.valid_uniform_starts(p.env, jax.random.PRNGKey(3), 4)
    for start in starts:
        keys = jax.random.split(jax.random.PRNGKey(0), 1)
        a, b = p.reset_to(keys, start[None]), r.reset_to(keys, start[None])
        assert isinstance(a.pipeline_state, PointState)
        for name in ("obs", "reward", "done", "metrics", "info"):
            jax.tree.map(lambda x, y: np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name),
                         getattr(a, name), getattr(b, name))


def test_step_moves_the_hand_to_the_clipped_target():
    """ee' = clip(ee + action_scale * clip(action, -1, 1), ee_low, ee_high) exactly; velocity = the
    displacement over one control step."""
    env = envs.make(POINT)
    step = jax.jit(env.step)
    rng = np.random.default_rng(0)
    state = env.reset_to(jax.random.PRNGKey(0), jnp.array([0.3, 0.3, 0.28]))  # near the workspace's corner
    for _ in range(10):
        action = rng.uniform(-2.0, 2.0, 3).astype(np.float32)
        ee = np.asarray(state.obs[:3])
        state = step(state, jnp.asarray(action))
        target = np.clip(ee + env.spec.action_scale * np.clip(action, -1, 1), env.spec.ee_low, env.spec.ee_high)
        np.testing.assert_allclose(np.asarray(state.obs[:3]), target, atol=1e-7)
        np.testing.assert_allclose(np.asarray(state.obs[3:6]), (target - ee) / 0.04, rtol=1e-5, atol=1e-5)
        np.testing.assert_array_equal(np.asarray(state.pipeline_state.qpos), np.asarray(state.obs[:3]))
    state = step(state, jnp.ones(3))
    state = step(state, jnp.ones(3))
    np.testing.assert_allclose(np.asarray(state.obs[:3]), env.spec.ee_high)  # held at the box's corner


# The MJX hand's position servos (critically damped, ~13 ms time constant) cover 85.7 % of a step
# from rest, on every axis, and later steps differ from the target by the hand's carried velocity:
# over 7,418 steps of random actions in free space, 9.0 mm median, 15.7 mm largest (0.31 of the
# 5 cm action scale), the direction within 16 degrees (cosine >= 0.961) wherever the commanded
# move exceeds 1 cm. The bounds leave room for another processor.
FROM_REST = (0.84, 0.87)
STEP_TOLERANCE = 0.4  # of action_scale: the largest |MJX displacement - point displacement| of a step
MIN_COSINE = 0.9


def test_step_follows_reach_s_kinematics_and_rules(fns):
    """Reach has no contact in the workspace box (obstacles are sensors; the fingertips stay 5 mm
    above the table), so its hand moves as its servos drive it. From the same states and actions
    the point hand lands where the MJX hand is heading, short of it by the servo lag above. And
    the rules are Reach's: moved by exactly the MJX hand's displacement, the point hand gets
    Reach's reward, flags and observation (random moves, a move into the wall, one to the goal)."""
    p, r = fns(POINT), fns(REACH)
    env, scale = p.env, p.env.spec.action_scale
    starts, _ = sampling.valid_uniform_starts(env, jax.random.PRNGKey(3), 4)
    actions = list(np.asarray(jax.random.uniform(jax.random.PRNGKey(1), (4, 12, 3), minval=-1.5, maxval=1.5)))
    line = env.start_line(jnp.float32(0.0))
    starts = [*starts, line, env.goal + jnp.array([0.0, 0.08, 0.0])]
    actions += [np.tile(np.asarray((env.goal - line) / jnp.linalg.norm(env.goal - line)), (12, 1)),
                np.tile(np.array([0.0, -1.0, 0.0], np.float32), (12, 1))]
    keys = jax.random.split(jax.random.PRNGKey(0), 1)
    errors, cosines, ends = [], [], []
    for start, episode in zip(starts, actions):
        state = r.reset_to(keys, start[None])
        for t, a in enumerate(episode):
            mjx = r.step(state, jnp.asarray(a)[None])
            # the point hand from the MJX hand's own position and velocity
            here = state.replace(pipeline_state=PointState(qpos=state.pipeline_state.qpos,
                                                           qvel=state.pipeline_state.qvel))
            point = p.step(here, jnp.asarray(a)[None])
            d_mjx = np.asarray(mjx.obs[0, :3] - state.obs[0, :3])
            d_point = np.asarray(point.obs[0, :3] - state.obs[0, :3])
            if t == 0:  # from rest: the same direction, 85.7 % of the way
                moved = np.abs(d_point) > 1e-3
                ratio = d_mjx[moved] / d_point[moved]
                assert np.all((ratio > FROM_REST[0]) & (ratio < FROM_REST[1])), ratio
            errors.append(np.linalg.norm(d_mjx - d_point))
            if np.linalg.norm(d_point) > 0.01:
                cosines.append(d_mjx @ d_point / (np.linalg.norm(d_mjx) * np.linalg.norm(d_point)))
            same_move, landed = d_mjx / scale, np.asarray(mjx.obs[0, :3])
            # (the MJX hand can sag a fraction of a millimetre out of the workspace box, where a
            # point hand moved by the same displacement is clipped)
            if np.abs(same_move).max() <= 1.0 and np.all((landed >= env.spec.ee_low) & (landed <= env.spec.ee_high)):
                q = p.step(here, jnp.asarray(same_move, jnp.float32)[None])
                np.testing.assert_allclose(np.asarray(q.obs[0, :3]), np.asarray(mjx.obs[0, :3]), atol=1e-6)
                np.testing.assert_array_equal(np.asarray(q.obs[0, 6:]), np.asarray(mjx.obs[0, 6:]))
                for name in ("reward", "done", "metrics"):
                    jax.tree.map(lambda x, y: np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name),
                                 getattr(q, name), getattr(mjx, name))
            if bool(mjx.done[0]):
                ends.append("touched" if float(mjx.metrics["touched"][0]) else "success")
                break
            state = mjx
    assert {"touched", "success"} <= set(ends), ends
    assert max(errors) < STEP_TOLERANCE * scale, max(errors)
    assert min(errors) > 0.0  # the MJX hand does lag: the two are different simulators
    assert min(cosines) > MIN_COSINE, min(cosines)


def test_straight_line_to_goal_touches_the_wall(fns):
    f = fns(POINT)
    start = f.env.start_line(jnp.float32(0.0))
    direction = np.asarray((f.env.goal - start) / jnp.linalg.norm(f.env.goal - start))
    steps = _run(f, start, [direction] * 20)
    first = next(i for i, s in enumerate(steps) if s.done)
    assert steps[first].reward == -1000.0
    assert steps[first].metrics["touched"] == 1.0 and steps[first].metrics["success"] == 0.0
    assert all(s.reward == -1.0 and not s.done for s in steps[:first])
    assert bool(f.env.hand_touches(jnp.asarray(steps[first].obs[:3])))


def test_success_gives_plus_1000_and_ends(fns):
    f = fns(POINT)
    goal = np.asarray(f.env.goal)
    steps = _run(f, goal + np.array([0.0, 0.12, 0.0]), [np.array([0.0, -1.0, 0.0])] * 5)
    first = next(i for i, s in enumerate(steps) if s.done)
    assert first == 1  # 12 cm at 5 cm a step: 7 cm, then 2 cm from the goal (success radius 5 cm)
    assert steps[0].reward == -1.0
    assert steps[first].reward == 1000.0
    assert steps[first].metrics["success"] == 1.0 and steps[first].metrics["touched"] == 0.0
    np.testing.assert_allclose(steps[first].info["achieved"], goal + np.array([0.0, 0.02, 0.0]), atol=1e-6)


def test_time_limit_truncates(fns):
    f = fns(POINT)
    horizon = f.env.spec.horizon
    steps = _run(f, f.env.start_line(jnp.float32(0.1)), [np.zeros(3)] * horizon)
    assert [bool(s.done) for s in steps] == [False] * (horizon - 1) + [True]
    last = steps[-1]
    assert last.reward == -1.0 and last.metrics["truncated"] == 1.0 and last.info["truncation"] == 1.0
    assert last.obs[f.env.time_index] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_array_equal(last.obs[3:6], 0.0)  # zero actions: the point hand stands still


def test_valid_starts_and_the_start_line_are_reach_s():
    point, reach = envs.make(POINT), envs.make(REACH)
    probes = jax.vmap(point.uniform_start)(jax.random.split(jax.random.PRNGKey(4), 256))
    np.testing.assert_array_equal(jax.vmap(point.is_valid_start)(probes), jax.vmap(reach.is_valid_start)(probes))
    assert not bool(point.is_valid_start(jnp.array([-0.05, -0.1, 0.02])))  # inside the wall
    ys = jnp.linspace(-0.15, 0.15, 5)
    np.testing.assert_array_equal(jax.vmap(point.start_line)(ys), jax.vmap(reach.start_line)(ys))


def test_human_like_oracle_demos_from_rho0_succeed(fns):
    """The demo pool's demonstrator (rho_0, human-like noise and speed) on the point hand:
    measured 98.2 % and 99.1 % success on two sets of 1,000 starts, every failure a touch (noise
    near the wall, which no servo lag damps here; ``demo_pool.build`` repeats those). Success from
    uniform starts is ``tests/test_oracle.py``'s, which checks every task."""
    f = fns(POINT)
    keys = jax.random.split(jax.random.PRNGKey(2), 64)
    starts = jax.vmap(f.env.sample_start)(keys)
    tr = f.demos(starts, keys, *oracle.human_like(f.env))
    success = np.asarray(tr.success)
    assert success.sum() >= 61, success.sum()  # 95 %; 63 of these 64
    touched = np.any(np.asarray(tr.reward) == f.env.spec.reward_touch, axis=1)
    np.testing.assert_array_equal(touched, ~success)  # never out of time
    assert 5 < float(np.mean(tr.length[success])) < 60  # around the wall at half throttle


def test_an_episode_on_the_point_hand_can_be_viewed(tmp_path):
    """``envs.view``'s HTML page (``train.py eval --view`` of a point run): every replayed state,
    the hand body exactly at the EE."""
    import json
    import re

    from envs import view

    env = envs.make(POINT, horizon=20)
    policy, carry0, key = view.oracle_rollout_args(env, jax.random.PRNGKey(0), noise=0.0, speed=1.0)
    result = view.write_rollout(env, policy, carry0, env.start_line(0.0), key, tmp_path / "point.html")
    assert result["success"]
    payload = re.search(r'<script type="application/json" id="brax-system">(.*?)</script>',
                        result["path"].read_text(), re.S)
    frames = np.array([f["pos"][0] for f in json.loads(payload.group(1))["states"]["x"]])
    np.testing.assert_allclose(frames, result["states"], atol=1e-7)


@pytest.mark.slow  # (compiles the MJX oracle for 64 episodes: ~1-2 min on 2 cores)
def test_oracle_demos_take_as_long_as_on_reach(fns):
    """At full speed without noise the oracle's demos from the same starts end within a step of
    Reach's (measured: all 64 succeed on both, at most 1 step apart); with human-like noise the
    mean length is within 15 % (measured 8.5 against 9.5 steps)."""
    p, r = fns(POINT), fns(REACH)
    starts, _ = sampling.valid_uniform_starts(p.env, jax.random.PRNGKey(11), 64)
    keys = jax.random.split(jax.random.PRNGKey(12), 64)
    a, b = p.demos(starts, keys, 0.0, 1.0), r.demos(starts, keys, 0.0, 1.0)
    assert bool(a.success.all()) and bool(b.success.all())
    assert int(jnp.abs(a.length - b.length).max()) <= 1
    a, b = p.demos(starts, keys, 0.2, 0.5), r.demos(starts, keys, 0.2, 0.5)
    assert abs(float(a.length.mean()) / float(b.length.mean()) - 1.0) < 0.15
