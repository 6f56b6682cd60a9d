"""MJX task environments of the paper on the Brax env API, and a registry to build them.

    env = envs.make("ReachWithObstacleV0")             # the paper's task
    env = envs.make("PushWithObstacleV1", horizon=200)  # with a TaskSpec field overridden
"""

from __future__ import annotations

import dataclasses

from envs.base import ObstacleEnv
from envs.push import PushWithObstacle
from envs.reach import ReachWithObstacle
from envs.tasks import TASKS, Box, TaskSpec

_CLASSES = {"reach": ReachWithObstacle, "push": PushWithObstacle}


def names() -> list[str]:
    return sorted(TASKS)


def spec(name: str, **overrides) -> TaskSpec:
    """The task's ``TaskSpec`` with ``overrides`` applied; clear errors for bad names."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; valid task names: {', '.join(names())}")
    fields = {f.name for f in dataclasses.fields(TaskSpec)} - {"name", "kind"}
    bad = sorted(set(overrides) - fields)
    if bad:
        raise ValueError(f"unknown override(s) {bad} for task {name}; valid fields: {', '.join(sorted(fields))}")
    return dataclasses.replace(TASKS[name], **overrides)


def make(name: str, **overrides) -> ObstacleEnv:
    """Builds task ``name`` (one of ``names()``) with ``TaskSpec`` fields overridden."""
    s = spec(name, **overrides)
    return _CLASSES[s.kind](s)


__all__ = ["Box", "ObstacleEnv", "TaskSpec", "make", "names", "spec"]
