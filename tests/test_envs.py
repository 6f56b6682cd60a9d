"""Task rules: rewards, termination, resets, batching, registry errors, push stability."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import envs
from envs.reach import ReachWithObstacle

REACH = ["ReachWithObstacleV0", "ReachWithObstacleV1"]
# The batch a Reach task is stepped at here, so that each compiles one step and one reset: V0 at 1
# (as tests/test_point_env.py steps it), V1 at 64 (the mixed-starts tests below).
BATCH = {"ReachWithObstacleV0": 1, "ReachWithObstacleV1": 64}


def _run(fns, starts, actions):
    """Steps a batch with a fixed per-step action list; returns per-step (reward, done, metrics)."""
    state = fns.reset_to(jax.random.split(jax.random.PRNGKey(0), len(starts)), starts)
    out = []
    for a in actions:
        state = fns.step(state, a)
        out.append((np.asarray(state.reward), np.asarray(state.done), jax.tree.map(np.asarray, state.metrics), state))
    return out


def test_unknown_task_and_override_give_clear_errors():
    with pytest.raises(ValueError,
                       match="valid task names: PointReachV0, PushWithObstacleV0, PushWithObstacleV1, Reach"):
        envs.make("ReachWithObstacleV9")
    with pytest.raises(ValueError, match="unknown override.*horizon"):
        envs.make("ReachWithObstacleV0", horizn=3)


def test_physics_presets_reach_the_mujoco_model_and_keep_the_control_step():
    for name, preset in envs.PHYSICS.items():
        env = envs.make("PushWithObstacleV0", physics=name)
        s, opt = env.spec, env.mj_model.opt
        assert {k: getattr(s, k) for k in preset} == preset
        assert (opt.timestep, opt.iterations, opt.ls_iterations) == (s.timestep, s.solver_iterations, s.ls_iterations)
        assert opt.solver == (mujoco.mjtSolver.mjSOL_CG if name == "cg" else mujoco.mjtSolver.mjSOL_NEWTON)
        assert env.dt == pytest.approx(0.04)  # one control step, whatever the substeps
    assert envs.make("ReachWithObstacleV0", physics="fast", substeps=4).spec.substeps == 4  # overrides win
    with pytest.raises(ValueError, match="unknown physics preset 'quick'; valid presets: default"):
        envs.make("ReachWithObstacleV0", physics="quick")
    with pytest.raises(ValueError, match="unknown solver 'pgs'; valid solvers"):
        envs.make("ReachWithObstacleV0", solver="pgs")


@pytest.mark.parametrize("name", REACH)
def test_straight_line_to_goal_touches_the_wall(fns, name):
    f = fns(name)
    env = f.env
    start = jnp.tile(env.start_line(jnp.array(0.0))[None], (BATCH[name], 1))
    direction = (env.goal - start[0]) / jnp.linalg.norm(env.goal - start[0])
    steps = _run(f, start, [jnp.tile(direction[None], (BATCH[name], 1))] * 20)
    first_done = next(i for i, s in enumerate(steps) if s[1][0])
    reward, _, metrics, _ = steps[first_done]
    assert reward[0] == -1000.0 and metrics["touched"][0] == 1.0 and metrics["success"][0] == 0.0
    assert all(s[0][0] == -1.0 for s in steps[:first_done])


@pytest.mark.parametrize("name", ["ReachWithObstacleV0", "PushWithObstacleV0"])
def test_success_gives_plus_1000_and_ends(fns, name):
    f = fns(name)
    env = f.env
    goal = np.asarray(env.goal)
    if isinstance(env, ReachWithObstacle):
        start = goal + np.array([0.0, 0.08, 0.0])
        action = np.array([0.0, -1.0, 0.0])
    else:  # cube 8 cm beside the goal, hand just behind it: a push along +y reaches the goal
        start = np.concatenate([goal + np.array([0.0, -0.08, 0.0]), goal + np.array([0.0, -0.135, -0.005])])
        action = np.array([0.0, 0.5, 0.0])
    assert bool(env.is_valid_start(jnp.asarray(start)))
    steps = _run(f, jnp.asarray(start)[None], [jnp.asarray(action)[None]] * 15)
    first_done = next(i for i, s in enumerate(steps) if s[1][0])
    reward, _, metrics, _ = steps[first_done]
    assert reward[0] == 1000.0 and metrics["success"][0] == 1.0 and metrics["touched"][0] == 0.0


def test_time_limit_truncates(fns):
    f = fns("ReachWithObstacleV0")
    start = f.env.start_line(jnp.array(0.1))[None]
    steps = _run(f, start, [jnp.zeros((1, 3))] * f.env.spec.horizon)
    dones = [bool(s[1][0]) for s in steps]
    assert dones == [False] * (f.env.spec.horizon - 1) + [True]
    last = steps[-1]
    assert last[0][0] == -1.0 and last[2]["truncated"][0] == 1.0 and last[3].info["truncation"][0] == 1.0
    assert float(last[3].obs[0, f.env.time_index]) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("name", ["ReachWithObstacleV1", "PushWithObstacleV1"])
def test_reset_to_places_what_it_is_given_and_64_mixed_starts_step_in_one_call(fns, name):
    f = fns(name)
    env = f.env
    from envs import sampling

    starts, ok = sampling.valid_uniform_starts(env, jax.random.PRNGKey(3), 64)
    assert bool(ok.all())
    state = f.reset_to(jax.random.split(jax.random.PRNGKey(0), 64), starts)
    placed = jax.vmap(env.state_of)(state.pipeline_state)
    np.testing.assert_allclose(placed, starts, atol=1e-6)
    assert len(np.unique(np.asarray(starts[:, 0]))) == 64  # genuinely mixed
    nxt = f.step(state, jnp.zeros((64, 3)))
    assert nxt.obs.shape == (64, env.observation_size) and nxt.reward.shape == (64,)
    np.testing.assert_allclose(nxt.obs[:, 0:3], state.obs[:, 0:3], atol=5e-3)  # at rest, holds still


@pytest.mark.parametrize("name", ["ReachWithObstacleV1", "PushWithObstacleV1"])
def test_bang_bang_actions_from_anywhere_in_the_start_area_keep_observations_finite(fns, name):
    """No NaN/inf from the physics at the extremes: any start of the start area, any actions."""
    f = fns(name)
    starts = jax.vmap(f.env.uniform_start)(jax.random.split(jax.random.PRNGKey(5), 64))
    state = f.reset_to(jax.random.split(jax.random.PRNGKey(0), 64), starts)
    actions = jnp.sign(jax.random.normal(jax.random.PRNGKey(6), (f.env.spec.horizon, 64, 3)))
    for a in actions:
        state = f.step(state, a)
        assert bool(jnp.isfinite(state.obs).all() & jnp.isfinite(state.reward).all())


def test_cube_rests_stably_and_obs_layout(fns):
    f = fns("PushWithObstacleV0")
    env = f.env
    start = env.start_line(jnp.array(0.05))[None]
    steps = _run(f, start, [jnp.zeros((1, 3))] * 30)
    obs = np.asarray(steps[-1][3].obs[0])
    np.testing.assert_allclose(obs[6:9], np.asarray(start[0, :3]), atol=1e-3)  # cube position
    assert np.abs(obs[9:12]).max() < 1e-2 and np.abs(obs[12:18]).max() < 1e-2  # no drift, no spin
    np.testing.assert_allclose(obs[19:22], np.asarray(env.goal))


def test_valid_start_rejects_obstacles_and_outside():
    env = envs.make("ReachWithObstacleV0")
    assert bool(env.is_valid_start(jnp.array([0.15, 0.0, 0.02])))
    assert not bool(env.is_valid_start(jnp.array([-0.05, -0.1, 0.02])))  # inside the wall
    assert not bool(env.is_valid_start(jnp.array([0.3, 0.0, 0.02])))  # outside the area
    push = envs.make("PushWithObstacleV0")
    assert not bool(push.is_valid_start(jnp.array([-0.15, 0.0, 0.02, -0.15, 0.0, 0.02])))  # hand in cube
