"""A thin Gymnasium view of the MJX tasks, for tools that speak Gymnasium (SB3, CleanRL, checkers).

The Brax env stays the source of truth: these classes jit its ``reset``/``reset_to``/``step`` once
per wrapper, keep the PRNG key on the host and return NumPy. Gymnasium is an optional extra
(``pip install -e .[gym]``); ``import envs`` never imports this module.

    env = GymnasiumEnv("ReachWithObstacleV0", seed=0)
    register_gymnasium(); gymnasium.make("clfd/ReachWithObstacleV0-v0", horizon=60)
"""

from __future__ import annotations

import os
import sys
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
    from gymnasium.vector.utils import batch_space
except ImportError as err:  # pragma: no cover - depends on the environment
    raise ImportError(
        "envs.gym_wrapper needs gymnasium (an optional extra): pip install 'gymnasium>=1.0' or -e '.[gym]'"
    ) from err

import envs
from envs import view
from envs.base import ObstacleEnv

# Gymnasium >= 1.1 names its autoreset conventions; this vector env follows next-step autoreset.
_AutoresetMode = getattr(gymnasium.vector, "AutoresetMode", None)
ID_PREFIX = "clfd/"
ID_VERSION = "-v0"


def _build(name_or_env: str | ObstacleEnv, overrides: dict) -> ObstacleEnv:
    if isinstance(name_or_env, str):
        return envs.make(name_or_env, **overrides)
    if overrides:
        raise ValueError(f"overrides {sorted(overrides)} need a task name, not an already built env")
    return name_or_env


def _seed_key(seed: int | None) -> jax.Array:
    """A JAX key from ``seed``, or from fresh OS entropy when ``seed`` is None (Gymnasium's convention)."""
    if seed is None:
        seed = int(np.random.SeedSequence().generate_state(1)[0])
    return jax.random.PRNGKey(seed)


JOINT_LIMIT_MARGIN = 0.01  # [m] MuJoCo's joint limits are soft: a hand pushed into one may pass it slightly


def observation_bounds(env: ObstacleEnv) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation: finite where the task's geometry bounds the entry, +-inf
    where nothing does (velocities, the cube's position), which ``check_env`` notes. The layouts
    are in ``envs/reach.py`` and ``envs/push.py``."""
    n = env.observation_size
    low, high = np.full(n, -np.inf, np.float32), np.full(n, np.inf, np.float32)
    hand = np.asarray(env.mj_model.jnt_range[:3], np.float32)  # the hand's slide joints x, y, z
    hand_low, hand_high = hand[:, 0] - JOINT_LIMIT_MARGIN, hand[:, 1] + JOINT_LIMIT_MARGIN
    low[0:3], high[0:3] = hand_low, hand_high  # EE position
    low[n - 3:], high[n - 3:] = hand_low, hand_high  # the goal, which the hand must reach
    low[env.time_index], high[env.time_index] = -1e-6, 1.0 + 1e-6  # 1 - t / T, as float32 rounds it
    low[env.angle_obs], high[env.angle_obs] = -np.float32(np.pi), np.float32(np.pi)  # Push: the cube's roll, pitch, yaw
    return low, high


def _spaces(env: ObstacleEnv) -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(*observation_bounds(env), (env.observation_size,), np.float32)
    act = spaces.Box(-1.0, 1.0, (env.action_size,), np.float32)
    return obs, act


def _info(state) -> dict[str, np.ndarray]:
    """Host-side info (numpy; batched if ``state`` is). ``is_success`` is what SB3 loggers read."""
    m, i = state.metrics, state.info

    def scalar(a):  # 0-d array -> numpy scalar (np.bool_, np.int64)
        return a[()] if a.ndim == 0 else a

    success = scalar(np.asarray(m["success"]) > 0)
    return {
        "success": success,
        "is_success": success,
        "touched": scalar(np.asarray(m["touched"]) > 0),
        "truncated": scalar(np.asarray(m["truncated"]) > 0),
        "achieved": np.asarray(i["achieved"], dtype=np.float32),
        "steps": scalar(np.asarray(i["steps"]).astype(np.int64)),
    }


def _host(state) -> tuple[np.ndarray, dict, Any, Any]:
    """One device->host transfer of what a step returns."""
    obs, reward, metrics, info = jax.device_get((state.obs, state.reward, state.metrics, state.info))
    host = state.replace(obs=obs, reward=reward, metrics=metrics, info=info)
    return np.asarray(obs, dtype=np.float32), _info(host), reward, metrics


class _BraxBacked:
    """What both Gymnasium views expose of the Brax env behind them."""

    @property
    def task_spec(self) -> envs.TaskSpec:
        # ``spec`` is Gymnasium's EnvSpec (set by gymnasium.make); the task's own is here.
        return self.env.spec

    @property
    def state(self):
        """The current Brax state, batched for the vector env (e.g. for ``env.state_of``)."""
        return self._state

    def _start(self, options: dict | None, shape: tuple[int, ...]) -> np.ndarray | None:
        """``options["start"]`` as float32 of ``shape``; None where none is given."""
        start = (options or {}).get("start")
        if start is None:
            return None
        start = np.asarray(start, dtype=np.float32)
        if start.shape != shape:
            raise ValueError(f"options['start'] must have shape {shape}, got {start.shape}")
        return start

    def _stepped(self, action):
        """The Brax state after ``action`` (float32, in the action space's shape) from the current one."""
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        return self._step(self._state, np.asarray(action, dtype=np.float32).reshape(self.action_space.shape))


def _flags(metrics) -> tuple[np.ndarray, np.ndarray]:
    """(terminated, truncated) from a step's host metrics: success or touch; the task's time limit."""
    terminated = (np.asarray(metrics["success"]) > 0) | (np.asarray(metrics["touched"]) > 0)
    return terminated, np.asarray(metrics["truncated"]) > 0


class GymnasiumEnv(_BraxBacked, gymnasium.Env):
    """One task as a ``gymnasium.Env``.

    ``terminated`` = success or touch (no bootstrapping past it); ``truncated`` = the task's own
    time limit (``TaskSpec.horizon``), so no ``TimeLimit`` wrapper is needed. Same seed and same
    actions give the same observations: all randomness comes from the key kept here.
    ``reset(options={"start": [0.15, 0.0, 0.02]})`` starts from a start vector, like ``reset_to``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}  # one frame per 0.04 s control step

    def __init__(self, name_or_env: str | ObstacleEnv, seed: int | None = None, render_mode: str | None = None,
                 width: int = 640, height: int = 480, **overrides):
        self.env = _build(name_or_env, overrides)
        self.observation_space, self.action_space = _spaces(self.env)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r}: this env renders {self.metadata['render_modes']} (or None)")
        self.render_mode, self._size = render_mode, (height, width)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / float(self.env.dt))}
        self._renderer = self._mj_data = None
        # Jitted once per wrapper: every later call reuses the compiled MJX functions.
        self._reset = jax.jit(self.env.reset)
        self._reset_to = jax.jit(self.env.reset_to)
        self._step = jax.jit(self.env.step)
        self._key = _seed_key(seed)
        self._state = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        self._key, key = jax.random.split(self._key)
        start = self._start(options, (self.env.start_size,))
        self._state = self._reset(key) if start is None else self._reset_to(key, start)
        obs, info, _, _ = _host(self._state)
        return obs, info

    def step(self, action):
        self._state = self._stepped(action)
        obs, info, reward, metrics = _host(self._state)
        terminated, truncated = _flags(metrics)
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self) -> np.ndarray | None:
        """The current state as an RGB frame [height, width, 3] (``render_mode="rgb_array"``), seen
        by the camera of ``envs.view``'s GIFs; None for ``render_mode=None``. Without a display it
        needs ``MUJOCO_GL=egl`` (or ``osmesa``) set before MuJoCo is imported."""
        if self.render_mode is None:
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            self._renderer, self._mj_data = _renderer(self.env.mj_model, *self._size), mujoco.MjData(self.env.mj_model)
        self._mj_data.qpos[:] = np.asarray(self._state.pipeline_state.qpos)
        mujoco.mj_forward(self.env.mj_model, self._mj_data)
        self._renderer.update_scene(self._mj_data, camera=view.camera())
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()


def _renderer(model, height: int, width: int):
    """A ``mujoco.Renderer``, or ``view.RenderUnavailable`` saying how to get one."""
    if not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
        raise view.RenderUnavailable(
            "rgb_array rendering needs OpenGL, and there is no display here: start Python with MUJOCO_GL=egl "
            "(or MUJOCO_GL=osmesa, software rendering) in the environment, so MuJoCo picks an offscreen backend "
            "when it is imported")
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as e:  # noqa: BLE001  (GL backends fail with assorted errors)
        raise view.RenderUnavailable(f"mujoco.Renderer failed with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}: {e}; "
                                     "try MUJOCO_GL=egl or MUJOCO_GL=osmesa") from None


class GymnasiumVectorEnv(_BraxBacked, gymnasium.vector.VectorEnv):
    """``num_envs`` copies of one task in a single ``jax.vmap``-ed, jitted call.

    Next-step autoreset (Gymnasium's default): the step after a sub-env terminates or truncates
    ignores its action and returns its reset observation with reward 0 and both flags False.
    ``reset(options={"start": starts})`` takes ``starts`` of shape (num_envs, start_size);
    ``options={"reset_mask": mask}`` resets only the masked sub-envs.
    """

    def __init__(self, name_or_env: str | ObstacleEnv, num_envs: int, seed: int | None = None, **overrides):
        super().__init__()
        self.env = _build(name_or_env, overrides)
        self.num_envs = int(num_envs)
        self.single_observation_space, self.single_action_space = _spaces(self.env)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"render_modes": []}
        if _AutoresetMode is not None:
            self.metadata["autoreset_mode"] = _AutoresetMode.NEXT_STEP
        self._reset = jax.jit(jax.vmap(self.env.reset))
        self._reset_to = jax.jit(jax.vmap(self.env.reset_to))
        self._step = jax.jit(jax.vmap(self.env.step))
        # Per-env select between two batched states: cheap to compile, keeps reset and step separate.
        def select(mask, a, b):
            return jax.tree.map(lambda x, y: jnp.where(mask.reshape((-1,) + (1,) * (x.ndim - 1)), x, y), a, b)

        self._select = jax.jit(select)
        self._key = _seed_key(seed)
        self._state = None
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def _keys(self) -> jax.Array:
        self._key, key = jax.random.split(self._key)
        return jax.random.split(key, self.num_envs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        options = options or {}
        keys = self._keys()
        start = self._start(options, (self.num_envs, self.env.start_size))
        fresh = self._reset(keys) if start is None else self._reset_to(keys, start)
        mask = options.get("reset_mask")
        if mask is None or self._state is None:
            self._state = fresh
            self._autoreset[:] = False
        else:
            mask = np.asarray(mask, dtype=bool).reshape(self.num_envs)
            self._state = self._select(mask, fresh, self._state)
            self._autoreset[mask] = False
        obs, info, _, _ = _host(self._state)
        return obs, info

    def step(self, actions):
        state = self._stepped(actions)
        redo = self._autoreset.copy()
        if redo.any():
            state = self._select(redo, self._reset(self._keys()), state)
        self._state = state
        obs, info, reward, metrics = _host(state)
        terminated, truncated = _flags(metrics)
        # A fresh reset state already has reward 0 and all flags 0; make it explicit anyway.
        reward = np.where(redo, 0.0, np.asarray(reward)).astype(np.float32)
        terminated &= ~redo
        truncated &= ~redo
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, info


def gym_id(name: str) -> str:
    """The Gymnasium id of task ``name``, e.g. ``clfd/ReachWithObstacleV0-v0``."""
    return f"{ID_PREFIX}{name}{ID_VERSION}"


def register_gymnasium() -> list[str]:
    """Registers every task with Gymnasium (idempotent); returns the ids.

    ``gymnasium.make(id, **overrides)`` then builds a ``GymnasiumEnv`` and
    ``gymnasium.make_vec(id, num_envs, vectorization_mode="vector_entry_point")`` a
    ``GymnasiumVectorEnv``; keyword arguments are ``TaskSpec`` overrides (and ``seed``).
    """
    ids = []
    for name in envs.names():
        env_id = gym_id(name)
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=f"{__name__}:GymnasiumEnv",
                vector_entry_point=f"{__name__}:GymnasiumVectorEnv",
                # the task's own time limit, which GymnasiumEnv also reports as truncation
                max_episode_steps=envs.spec(name).horizon,
                kwargs={"name_or_env": name},
            )
        ids.append(env_id)
    return ids


__all__ = ["GymnasiumEnv", "GymnasiumVectorEnv", "gym_id", "register_gymnasium"]
