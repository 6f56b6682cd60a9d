"""MJX task environments of the paper on the Brax env API, built from the task registry
(``envs/tasks.py``). (Also ``PointReachV0``: Reach's rules on a kinematic pure-JAX hand, for
tests; envs/point.py.)

    env = envs.make("ReachWithObstacleV0")             # the paper's task (or its short name, reach_v0)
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

from envs import tasks  # noqa: E402
from envs.base import ObstacleEnv  # noqa: E402
from envs.task_spec import PHYSICS, Box, TaskSpec  # noqa: E402
from envs.tasks import names  # noqa: E402


def mjx_names() -> list[str]:
    """The tasks MuJoCo MJX steps (what physics benchmarks time; not the pure-JAX point task)."""
    return [n for n in names() if tasks.find(n).kind.sim == "mjx"]


def spec(name: str, physics: str = "default", **overrides) -> TaskSpec:
    """The task's ``TaskSpec`` (``name``: its env or short name) with a ``PHYSICS`` preset, then
    ``overrides``, applied; clear errors for bad names."""
    base = tasks.find(name).spec
    if physics not in PHYSICS:
        raise ValueError(f"unknown physics preset {physics!r}; valid presets: {', '.join(PHYSICS)}")
    overrides = {**PHYSICS[physics], **overrides}
    fields = {f.name for f in dataclasses.fields(base)} - {"name"}
    bad = sorted(set(overrides) - fields)
    if bad:
        raise ValueError(f"unknown override(s) {bad} for task {name}; valid fields: {', '.join(sorted(fields))}")
    return dataclasses.replace(base, **overrides)


def make(name: str, physics: str = "default", **overrides) -> ObstacleEnv:
    """Builds task ``name`` (an env name of ``names()`` or its short name) with a physics preset and
    ``TaskSpec`` fields overridden, as its kind's env class."""
    return tasks.find(name).kind(spec(name, physics, **overrides))


__all__ = ["PHYSICS", "Box", "ObstacleEnv", "TaskSpec", "make", "mjx_names", "names", "spec"]
