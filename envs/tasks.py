"""The tasks, one record each (``Task``), in the one registry every layer reads (``TASKS``, by short
name; geometry from the paper's panda-gym tasks).

A new task is one entry here (or one ``register`` call); a new kind of task, one env class beside
the others (``envs/reach.py``, ``envs/push.py``).
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

from envs.base import ObstacleEnv
from envs.point import PointReach
from envs.push import PushWithObstacle
from envs.reach import ReachWithObstacle
from envs.task_spec import Box, TaskSpec


@dataclasses.dataclass(frozen=True)
class Task:
    short: str  # CLI (``--task``) and run-folder name
    kind: type[ObstacleEnv]  # the env class ``envs.make`` builds with ``spec``
    spec: TaskSpec  # the env's parameters; ``spec.name`` is the env's name, which a demo pool records
    budget: int  # env-step budget of the reproduction's sweeps
    checkpoints: tuple[int, ...]  # env steps at which the reproduction's table reads the mean success
    # method -> the paper's result, quoted, never used
    paper: Mapping[str, str] = dataclasses.field(default_factory=dict)
    in_paper: bool = False  # one of the paper's tasks: ``reproduce`` runs it by default

    @property
    def env(self) -> str:
        return self.spec.name


_WALL = Box(center=(-0.05, -0.1, 0.075), size=(0.02, 0.2, 0.15))
_COLUMN = Box(center=(0.0, 0.08, 0.09), size=(0.05, 0.05, 0.18))
_REACH_V0 = TaskSpec(name="ReachWithObstacleV0", goal=(-0.15, 0.0, 0.02), obstacles=(_WALL,), start_x=0.15)
_PUSH_V0 = TaskSpec(name="PushWithObstacleV0", goal=(0.1, 0.0, 0.02),
                    obstacles=(Box(center=(-0.11, 0.0, 0.01), size=(0.02, 0.1, 0.02)),), start_x=-0.15)
_PUSH_V1_BARS = (Box(center=(-0.05, 0.01, 0.01), size=(0.01, 0.1, 0.02)),
                 Box(center=(0.05, -0.1, 0.01), size=(0.01, 0.1, 0.02)))

# The paper's four tasks. Budgets: the paper gives none; EARLY converges at ~70k on ReachV0,
# which with the 10k-step convergence window needs >= 80k; the authors' task code runs 0.7M
# (1M commented out) env steps for push tasks. Checkpoints: how fast, where all methods end at
# 1.00. The paper's results are its text's and Fig. 4's (10 seeds): final success and, where
# given, the env step of convergence.
TASKS: dict[str, Task] = {t.short: t for t in (
    Task("reach_v0", ReachWithObstacle, _REACH_V0, 100_000, (20_000, 50_000), in_paper=True, paper=(
        {"clfd": "100 % (~22k)", "early": "100 % (~70k)", "awac": "~40 %", "ddpgfd_bc": "~0 %"})),
    Task("reach_v1", ReachWithObstacle,
         dataclasses.replace(_REACH_V0, name="ReachWithObstacleV1", obstacles=(_WALL, _COLUMN)),
         100_000, (20_000, 50_000), in_paper=True, paper=(
             {"clfd": "100 %", "early": "fails", "awac": "fails", "ddpgfd_bc": "fails"})),
    Task("push_v0", PushWithObstacle, _PUSH_V0, 1_000_000, (100_000, 500_000), in_paper=True, paper=(
        {"clfd": "100 %", "early": "~40 %", "awac": "~30 %", "ddpgfd_bc": "~5 %"})),
    # PushV1's detour around two bars has more turns: its oracle circles the cube low to a new push
    # direction instead of lifting over it (at the human pace it runs into the 120 steps otherwise).
    Task("push_v1", PushWithObstacle, dataclasses.replace(_PUSH_V0, name="PushWithObstacleV1", obstacles=_PUSH_V1_BARS,
                                                          push_orbit=2.5),
         1_000_000, (100_000, 500_000), in_paper=True, paper=(
             {"clfd": "> 90 %", "early": "~40 %", "awac": "~70 %", "ddpgfd_bc": "fails"})),
    # ReachWithObstacleV0's geometry, rules and budget on the pure-JAX point hand: what the tests
    # of methods, trainer and sweeps run on, so that they compile no MJX program.
    Task("point_reach_v0", PointReach, dataclasses.replace(_REACH_V0, name="PointReachV0"), 100_000, (20_000, 50_000)),
)}


def names() -> list[str]:
    """The env names of the tasks, sorted."""
    return sorted(t.env for t in TASKS.values())


def find(name: str) -> Task:
    """The task of a short name (``push_v0``) or an env name (``PushWithObstacleV0``): either names
    a task in a config or a command."""
    for task in TASKS.values():
        if name in (task.short, task.env):
            return task
    raise ValueError(f"unknown task {name!r}; valid task names: {', '.join(names())} "
                     f"(or their short names {', '.join(TASKS)})")


def register(task: Task) -> Task:
    """Adds ``task`` to ``TASKS`` (a short or env name already taken by another task is refused):

        tasks.register(Task("toy", PointReach, dataclasses.replace(TASKS["point_reach_v0"].spec, name="Toy"),
                            budget=2_000, checkpoints=(500, 1_000)))
    """
    for other in TASKS.values():
        if other.short != task.short and other.env == task.env:
            raise ValueError(f"env {task.env!r} already has the short name {other.short!r}")
    TASKS[task.short] = task
    return task


def paper_tasks() -> list[str]:
    """The short names of the paper's tasks, in the paper's order."""
    return [t.short for t in TASKS.values() if t.in_paper]


__all__ = ["TASKS", "Task", "find", "names", "paper_tasks", "register"]
