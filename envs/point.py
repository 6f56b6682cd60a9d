"""PointReachV0: ReachWithObstacleV0 on a kinematic point-mass hand, in pure JAX (no MJX).

Why it exists: every program that steps an MJX task costs 10-40 s of XLA compilation on a 2-core
CPU, and the tests of the methods, the trainer, sweeps, checkpoints and the demo pool (and quick
smoke runs, ``env.task=PointReachV0``) need the env *interface*, not MuJoCo's physics. The same
programs on this env compile in a few seconds.

What differs from Reach is only the simulator: each control step the end effector moves exactly
to the target that Reach's position servos chase,

    ee' = clip(ee + action_scale * clip(action, -1, 1), ee_low, ee_high),

and its velocity (observation ``[3:6]``) is that displacement over the control step (0.04 s).
The MJX hand lags its target (critically damped servos: from rest it covers ~80 % of a step);
``tests/test_point_env.py`` measures the difference. Everything else is Reach's own code
(``PointReach`` is a ``ReachWithObstacle``, so the oracle, curricula and start sampling treat it
as Reach): the task's ``TaskSpec``, observation layout (10), start vector (3), touching (the
hand's boxes, read from the same MuJoCo scene, against the obstacle boxes: ``hand_touches``),
rewards, success, time limit, valid starts and start line. The MuJoCo model is built
(host-side, ~1 ms) for that geometry, the Gymnasium wrapper's bounds and rendering, and
``envs.view``'s pages; nothing steps it. The env's ``pipeline_state`` is a ``PointState``
carrying ``qpos``/``qvel`` with Reach's layout (the hand's three slide joints). ``PointHand``
is that simulator for any kind whose joints are the hand's three slides.
Not for results: learning on it says nothing about the paper's tasks.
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
