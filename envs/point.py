"""PointReachV0: ReachWithObstacleV0 on a kinematic point-mass hand, in pure JAX (no MJX).

Why: a program that steps an MJX task compiles for 10-40 s on a 2-core CPU, and the tests of
methods, trainer, sweeps, checkpoints and the demo pool need the env interface, not MuJoCo's
physics; on this env they compile in seconds. Only the simulator differs from Reach: each control
step the hand lands on the target Reach's servos chase, ``ee' = clip(ee + action_scale *
clip(a, -1, 1), ee_low, ee_high)``, its velocity (obs ``[3:6]``) that displacement over 0.04 s
(the MJX hand lags: ``tests/test_point_env.py`` measures it). Everything else is Reach's code
(``PointReach`` is a ``ReachWithObstacle``); the MuJoCo model is built for geometry, bounds and
rendering, never stepped; ``pipeline_state`` is a ``PointState`` with Reach's ``qpos``/``qvel``.
``PointHand`` is this simulator for any kind whose joints are the hand's three slides. Not for
results: learning on it says nothing about the paper's tasks.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from brax.base import Transform
from brax.io import mjcf
from flax import struct

from envs.reach import ReachWithObstacle
from envs.scene import build_model
from envs.task_spec import TaskSpec


@struct.dataclass
class PointState:
    """The point hand's pipeline state: ``qpos`` the EE position, ``qvel`` its velocity (3,)."""

    qpos: jax.Array
    qvel: jax.Array

    @property
    def x(self) -> Transform:
        """The hand body's pose, as Brax's viewer reads it (``envs.view``): at the EE, unrotated."""
        return Transform(pos=self.qpos[None], rot=jnp.array([[1.0, 0.0, 0.0, 0.0]]))


class PointHand:
    """The MJX pipeline replaced by ``pipeline_step`` below, for a kind whose joints are the hand's
    three slides: mixed in before the kind's class (``PointReach``), which keeps its ``reset_to``
    and ``step`` (rewards, termination, metrics), observation, touching and starts. It never
    initialises the Brax ``PipelineEnv`` (``sys`` is built only for viewing)."""

    sim = "point"
    _backend = sim  # what Brax's ``backend`` reports

    def __init__(self, spec: TaskSpec):
        self.spec = spec
        self.mj_model = build_model(spec, self.add_bodies)  # geometry and rendering only
        self._task_arrays()

    @functools.cached_property
    def sys(self):
        """The scene as a Brax ``System``, for ``envs.view``'s HTML page only (never stepped)."""
        return mjcf.load_model(self.mj_model)

    @property
    def dt(self) -> float:
        """One control step [s], as on MJX (``timestep * substeps``)."""
        return self.spec.timestep * self.spec.substeps

    def pipeline_init(self, qpos: jax.Array, qvel: jax.Array, act=None, ctrl=None) -> PointState:
        del act, ctrl
        return PointState(qpos=jnp.asarray(qpos, jnp.float32), qvel=jnp.asarray(qvel, jnp.float32))

    def pipeline_step(self, pipeline_state: PointState, target: jax.Array) -> PointState:
        """The EE lands on ``target`` (``step`` already clipped it into the workspace box)."""
        return PointState(qpos=target, qvel=(target - pipeline_state.qpos) / self.dt)


class PointReach(PointHand, ReachWithObstacle):
    """Reach on the point hand (PointReachV0)."""
