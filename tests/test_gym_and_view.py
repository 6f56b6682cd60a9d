"""The Gymnasium view (envs/gym_wrapper.py) and the roll-out viewer (envs/view.py).

Both read only the Brax env interface and the MuJoCo model (for bounds and frames), so they run
on PointReachV0, ReachWithObstacleV0 with a point hand (``envs/point.py``): its programs compile
in seconds where an MJX task's take 10-40 s. One short-horizon env and one wrapper of each kind
serve the whole file (module scope).
"""

from __future__ import annotations

import json
import re

import jax
import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import envs  # noqa: E402
from envs import gym_wrapper, view  # noqa: E402

TASK = "PointReachV0"
HORIZON = 6
START = np.array([0.15, 0.05, 0.03], dtype=np.float32)
NEAR_WALL = np.array([0.0, -0.1, 0.02], dtype=np.float32)  # 4 cm in front of the wall (x in [-0.06, -0.04])


@pytest.fixture(scope="module")
def env():
    return envs.make(TASK, horizon=HORIZON)


@pytest.fixture(scope="module")
def genv(env):
    return gym_wrapper.GymnasiumEnv(env, seed=0)


@pytest.fixture(scope="module")
def venv(env):
    return gym_wrapper.GymnasiumVectorEnv(env, num_envs=2, seed=0)


# ----- GymnasiumEnv ---------------------------------------------------------------------------
def test_spaces_reset_and_info(genv, env):
    assert genv.observation_space.shape == (env.observation_size,) == (10,)
    assert genv.observation_space.dtype == np.float32
    assert genv.action_space.shape == (3,) and genv.action_space.dtype == np.float32
    np.testing.assert_array_equal(genv.action_space.low, -1.0)
    np.testing.assert_array_equal(genv.action_space.high, 1.0)

    obs, info = genv.reset(seed=1)
    assert obs.shape == (10,) and obs.dtype == np.float32
    assert genv.observation_space.contains(obs)
    s = env.spec
    # rho_0: on the start line, at rest, full time feature, goal appended.
    assert obs[0] == pytest.approx(s.start_x) and obs[2] == pytest.approx(s.start_z)
    assert abs(obs[1]) <= s.start_half_width
    np.testing.assert_allclose(obs[3:6], 0.0)
    assert obs[6] == 1.0
    np.testing.assert_allclose(obs[7:10], s.goal, atol=1e-6)
    for k in ("success", "touched", "truncated"):
        assert isinstance(info[k], np.bool_) and not info[k]
    assert isinstance(info["steps"], np.integer) and info["steps"] == 0
    np.testing.assert_allclose(info["achieved"], obs[:3])


def test_reset_options_start_places_the_ee(genv):
    obs, info = genv.reset(options={"start": START})
    np.testing.assert_allclose(obs[:3], START, atol=1e-6)
    np.testing.assert_allclose(info["achieved"], START, atol=1e-6)
    with pytest.raises(ValueError, match="shape"):
        genv.reset(options={"start": [0.1, 0.0]})


def test_step_types_and_time_limit_truncation(genv):
    genv.reset(options={"start": START})
    for t in range(1, HORIZON + 1):
        obs, reward, terminated, truncated, info = genv.step(np.zeros(3))
        assert obs.dtype == np.float32 and genv.observation_space.contains(obs)
        assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
        assert reward == -1.0 and not terminated
        assert info["steps"] == t
        assert obs[6] == pytest.approx(1.0 - t / HORIZON, abs=1e-6)
        assert truncated == (t == HORIZON) == bool(info["truncated"])


def test_touching_the_wall_terminates(genv):
    obs, _ = genv.reset(options={"start": NEAR_WALL})
    for _ in range(HORIZON):
        obs, reward, terminated, truncated, info = genv.step([-1.0, 0.0, 0.0])
        if terminated:
            break
    assert terminated and not truncated
    assert info["touched"] and not info["success"]
    assert reward == envs.spec(TASK).reward_touch


def _episode(genv, seed, actions):
    obs, _ = genv.reset(seed=seed)
    out = [obs]
    for a in actions:
        out.append(genv.step(a)[0])
    return np.stack(out)


def test_same_seed_same_observations(genv):
    actions = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.5], [0.3, -0.2, 0.0]]
    a = _episode(genv, 3, actions)
    b = _episode(genv, 3, actions)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[0, :3], a[-1, :3])  # the actions did move the hand
    c = _episode(genv, 4, actions)
    assert a[0, 1] != c[0, 1]  # another seed, another start on the line
    # Without a seed the key stream goes on: the next reset is a new start.
    genv.reset(seed=3)
    assert genv.reset()[0][1] != a[0, 1]


def test_register_and_make(env):
    ids = gym_wrapper.register_gymnasium()
    assert gym_wrapper.register_gymnasium() == ids  # idempotent
    assert ids == [f"clfd/{n}-v0" for n in envs.names()]
    made = gymnasium.make("clfd/ReachWithObstacleV0-v0", horizon=7)
    assert isinstance(made.unwrapped, gym_wrapper.GymnasiumEnv)
    assert made.unwrapped.task_spec.horizon == 7
    assert made.observation_space.shape == (10,) and made.action_space.shape == (3,)
    with pytest.raises(ValueError, match="valid task names"):
        gym_wrapper.GymnasiumEnv("NoSuchTask")


def test_observation_bounds_are_finite_where_the_geometry_bounds_them(genv):
    space = genv.observation_space
    finite = np.isfinite(space.low) & np.isfinite(space.high)
    assert finite.tolist() == [True] * 3 + [False] * 3 + [True] * 4  # EE | EE velocity | time, goal
    obs, _ = genv.reset(options={"start": START})
    seen = [obs] + [genv.step([-1.0, 1.0, 1.0])[0] for _ in range(HORIZON)]
    assert all(space.contains(o) for o in seen)
    push = gym_wrapper.observation_bounds(envs.make("PushWithObstacleV0"))
    assert np.isfinite(push[0]).tolist() == [True] * 3 + [False] * 6 + [True] * 3 + [False] * 6 + [True] * 4


def test_the_registered_spec_carries_the_task_time_limit():
    gym_wrapper.register_gymnasium()
    for name in envs.names():
        assert gymnasium.spec(gym_wrapper.gym_id(name)).max_episode_steps == envs.spec(name).horizon


RENDER_CHILD = """
import numpy as np
from envs.gym_wrapper import GymnasiumEnv
env = GymnasiumEnv("PointReachV0", seed=0, render_mode="rgb_array", width=64, height=48, horizon=3)
env.reset()
frame = env.render()
env.close()
assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0, (frame.shape, frame.std())
print("rendered")
"""


def test_rgb_array_rendering(genv):
    """In a fresh interpreter with the GL backend that works here (MuJoCo picks it at import); in
    this one, without a display or MUJOCO_GL, the error says what to set."""
    import os
    import subprocess
    import sys

    assert genv.render() is None  # render_mode None
    if not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY"):
        rgb = gym_wrapper.GymnasiumEnv(genv.env, render_mode="rgb_array")
        rgb._state = genv.state
        with pytest.raises(view.RenderUnavailable, match="MUJOCO_GL=egl"):
            rgb.render()
    try:
        gl = view.gl_backend()
    except view.RenderUnavailable as e:
        pytest.skip(str(e))
    proc = subprocess.run([sys.executable, "-c", RENDER_CHILD],
                          env=dict(os.environ, MUJOCO_GL=gl, PYOPENGL_PLATFORM=gl),
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and "rendered" in proc.stdout, proc.stderr[-3000:]


# ----- GymnasiumVectorEnv ---------------------------------------------------------------------
def test_vector_env_shapes_and_next_step_autoreset(venv, env):
    assert isinstance(venv, gymnasium.vector.VectorEnv) and venv.num_envs == 2
    assert venv.single_observation_space.shape == (10,) and venv.observation_space.shape == (2, 10)
    assert venv.single_action_space.shape == (3,) and venv.action_space.shape == (2, 3)
    mode = getattr(gymnasium.vector, "AutoresetMode", None)
    if mode is not None:
        assert venv.metadata["autoreset_mode"] == mode.NEXT_STEP

    obs, info = venv.reset(seed=0)
    assert obs.shape == (2, 10) and obs.dtype == np.float32 and venv.observation_space.contains(obs)
    assert info["steps"].shape == (2,) and info["achieved"].shape == (2, 3)
    assert obs[0, 1] != obs[1, 1]  # each sub-env draws its own start

    starts = np.stack([START, START + np.float32([-0.05, -0.1, 0.0])])
    obs, _ = venv.reset(options={"start": starts})
    np.testing.assert_allclose(obs[:, :3], starts, atol=1e-6)

    zeros = np.zeros((2, 3), np.float32)
    for t in range(1, HORIZON + 1):
        obs, reward, terminated, truncated, info = venv.step(zeros)
        assert reward.shape == terminated.shape == truncated.shape == (2,)
        assert terminated.dtype == truncated.dtype == np.bool_
        assert not terminated.any() and truncated.all() == (t == HORIZON)
    np.testing.assert_allclose(obs[:, :3], starts, atol=2e-3)  # zero actions: the hand stays put

    # Next step: both sub-envs restart from rho_0, their actions are ignored, reward 0, no flags.
    obs, reward, terminated, truncated, info = venv.step(np.ones((2, 3), np.float32))
    np.testing.assert_array_equal(reward, 0.0)
    assert not terminated.any() and not truncated.any()
    np.testing.assert_array_equal(info["steps"], 0)
    np.testing.assert_array_equal(obs[:, 6], 1.0)
    np.testing.assert_allclose(obs[:, 0], env.spec.start_x, atol=1e-6)
    np.testing.assert_allclose(obs[:, 3:6], 0.0)

    # Then they run again, and a masked reset restarts only the chosen sub-env.
    venv.step(zeros)
    obs, info = venv.reset(options={"reset_mask": np.array([True, False])})
    np.testing.assert_array_equal(info["steps"], [0, 1])


# ----- viewer ---------------------------------------------------------------------------------
def _html_states(text: str) -> list:
    payload = re.search(r'<script type="application/json" id="brax-system">(.*?)</script>', text, re.S).group(1)
    return json.loads(payload)["states"]["x"]


def test_the_html_page_shows_the_episode_with_the_network_off(env, tmp_path):
    """Headless Chromium, offline: the page loads every script from itself and builds the viewer."""
    import shutil

    sync_api = pytest.importorskip("playwright.sync_api", reason="pip install -e '.[test]' installs playwright")
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("needs Chromium (apt-get install chromium; .ci/run does)")
    policy, carry0, run_key = view.oracle_rollout_args(env, jax.random.PRNGKey(0), noise=0.0, speed=1.0)
    out = tmp_path / "reach.html"
    view.write_rollout(env, policy, carry0, env.start_line(0.0), run_key, out)
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, headless=True)
        try:
            page = browser.new_context(offline=True).new_page()
            requests, errors = [], []
            page.on("request", lambda r: requests.append(r.url))
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(out.as_uri())
            page.wait_for_function("window.viewer !== undefined && document.querySelector('canvas') !== null",
                                   timeout=60_000)
            frames = page.evaluate("window.viewer.system.states.x.length")
        finally:
            browser.close()
    assert not errors, errors
    assert [u for u in requests if not u.startswith("data:")] == [out.as_uri()]  # nothing from the network
    assert frames == len(_html_states(out.read_text()))


def test_write_rollout_html(env, tmp_path):
    key = jax.random.PRNGKey(0)
    policy, carry0, run_key = view.oracle_rollout_args(env, key, noise=0.0, speed=1.0)
    start = env.start_line(0.0)
    out = tmp_path / "sub" / "reach.html"
    result = view.write_rollout(env, policy, carry0, start, run_key, out)
    assert result["format"] == "html" and result["path"] == out
    text = out.read_text()
    assert out.stat().st_size > 0 and "<html" in text
    n = result["length"]
    assert 1 <= n <= HORIZON
    assert result["success"] or result["truncated"] or result["touched"]
    states = result["states"]
    assert states.shape == (n + 1, 3)
    np.testing.assert_allclose(states[0], np.asarray(start), atol=1e-6)
    assert states[-1, 0] < states[0, 0] - 0.1  # the oracle heads for the goal (at x = -0.15)
    # The page holds every replayed state: the hand body's position is the EE.
    frames = np.array([f["pos"][0] for f in _html_states(text)])
    assert frames.shape == (n + 1, 3)
    np.testing.assert_allclose(frames, states, atol=1e-6)


def test_video_needs_a_gl_context(env, tmp_path, monkeypatch):
    view.gl_backend.cache_clear()
    monkeypatch.setenv("MUJOCO_GL", "no-such-backend")
    try:
        with pytest.raises(view.RenderUnavailable, match="--format html"):
            view.write_video(env, [], tmp_path / "x.gif", "gif")
    finally:
        view.gl_backend.cache_clear()


def test_write_gif_if_rendering_works(env, genv, tmp_path):
    try:
        view.check_video("gif")
    except view.RenderUnavailable as e:
        pytest.skip(str(e))
    imageio = pytest.importorskip("imageio")
    genv.reset(options={"start": START})
    states = [genv.state.pipeline_state]
    for _ in range(3):
        genv.step([-1.0, 0.0, 0.0])
        states.append(genv.state.pipeline_state)
    out = tmp_path / "reach.gif"
    view.write_video(env, states, out, "gif", width=64, height=48)
    frames = imageio.v3.imread(out)
    assert frames.shape[0] == 4 and frames.shape[1:3] == (48, 64)
    assert not np.array_equal(frames[0], frames[-1])  # the hand moved


def test_cli_errors_exit_2(capsys):
    assert view.main(["--task", "NoSuchTask"]) == 2
    assert "valid task names" in capsys.readouterr().err
    assert view.main(["--task", TASK, "--start", "0.1,0.2"]) == 2
    assert "--start" in capsys.readouterr().err
