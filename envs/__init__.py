"""MJX task environments of the paper on the Brax env API, and a registry to build them.
(Also ``PointReachV0``: Reach's rules on a kinematic pure-JAX hand, for tests; envs/point.py.)

    env = envs.make("ReachWithObstacleV0")             # the paper's task
    env = envs.make("PushWithObstacleV1", horizon=200)  # with a TaskSpec field overridden
    env = envs.make("PushWithObstacleV0", physics="fast")  # with a physics preset (envs.PHYSICS)
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import warnings

# Two messages no user of these tasks can act on: mujoco.mjx prints "Failed to import warp" when
# the optional warp-lang package (its Warp backend, which these tasks do not use) is absent, and
# Brax warns on every model load that its own pipelines are unmaintained (these tasks step MJX).
with contextlib.redirect_stdout(io.StringIO()):
    import mujoco.mjx  # noqa: F401
warnings.filterwarnings("ignore", message="Brax System, piplines and environments are not actively",
                        category=UserWarning)

from envs.base import ObstacleEnv  # noqa: E402
from envs.point import PointReach  # noqa: E402
from envs.push import PushWithObstacle  # noqa: E402
from envs.reach import ReachWithObstacle  # noqa: E402
from envs.tasks import PHYSICS, TASKS, Box, TaskSpec  # noqa: E402

# The class of each task kind on MJX, and of each pure-JAX simulator (``TaskSpec.sim``).
_CLASSES = {"reach": ReachWithObstacle, "push": PushWithObstacle, "point": PointReach}


def names() -> list[str]:
    return sorted(TASKS)


def mjx_names() -> list[str]:
    """The tasks MuJoCo MJX steps (what physics benchmarks time; not the pure-JAX point task)."""
    return [n for n in names() if TASKS[n].sim == "mjx"]


def spec(name: str, physics: str = "default", **overrides) -> TaskSpec:
    """The task's ``TaskSpec`` with a ``PHYSICS`` preset, then ``overrides``, applied; clear
    errors for bad names."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; valid task names: {', '.join(names())}")
    if physics not in PHYSICS:
        raise ValueError(f"unknown physics preset {physics!r}; valid presets: {', '.join(PHYSICS)}")
    overrides = {**PHYSICS[physics], **overrides}
    fields = {f.name for f in dataclasses.fields(TaskSpec)} - {"name", "kind", "sim"}
    bad = sorted(set(overrides) - fields)
    if bad:
        raise ValueError(f"unknown override(s) {bad} for task {name}; valid fields: {', '.join(sorted(fields))}")
    return dataclasses.replace(TASKS[name], **overrides)


def make(name: str, physics: str = "default", **overrides) -> ObstacleEnv:
    """Builds task ``name`` (one of ``names()``) with a physics preset and ``TaskSpec`` fields overridden."""
    s = spec(name, physics, **overrides)
    return _CLASSES[s.kind if s.sim == "mjx" else s.sim](s)


__all__ = ["PHYSICS", "Box", "ObstacleEnv", "TaskSpec", "make", "mjx_names", "names", "spec"]
