"""The four tasks' parameters, as frozen dataclasses (geometry from the paper's panda-gym tasks),
and PointReachV0, ReachWithObstacleV0 on a pure-JAX point hand for fast tests (envs/point.py).

Coordinates in metres, table top at z = 0, x toward the far side. Boxes are (centre, full size).
``envs.make(name, **overrides)`` replaces any of these fields; everything a task needs to know
is here, so a new task variant is a new ``TaskSpec`` entry.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

Vec3 = tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class Box:
    center: Vec3
    size: Vec3  # full size, as in the reference tables

    @property
    def half(self) -> Vec3:
        return tuple(s / 2 for s in self.size)


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    name: str
    kind: Literal["reach", "push"]
    goal: Vec3
    obstacles: tuple[Box, ...]
    # Start line of the task's own start distribution rho_0: the moving object (EE for Reach,
    # cube for Push) at x = start_x, y ~ U[-start_half_width, start_half_width], z = start_z.
    start_x: float
    start_half_width: float = 0.15
    start_z: float = 0.02
    # Push only: where the EE starts in rho_0 (panda-gym's neutral pose in these coordinates).
    ee_neutral: Vec3 = (0.038, 0.0, 0.197)
    horizon: int = 120
    # What steps the task: MuJoCo MJX, or "point" (envs/point.py: Reach's rules on a kinematic
    # point-mass hand in pure JAX, for fast tests and smoke runs; no physics, not for results).
    sim: Literal["mjx", "point"] = "mjx"
    success_radius: float = 0.05
    action_scale: float = 0.05  # metres of EE displacement per unit action per control step
    timestep: float = 0.008  # physics timestep [s]
    substeps: int = 5  # physics steps per control step: 5 x 8 ms = 0.04 s
    solver_iterations: int = 10  # MuJoCo's constraint-solver iterations per physics step
    ls_iterations: int = 10  # and line-search iterations per solver iteration
    # Valid starts: the moving object's xy inside this square, clear of obstacles by the margin.
    start_area_half: float = 0.25
    start_margin: float = 0.01
    # Where the EE target is clipped to (the hand's workspace box): lo and hi corners.
    ee_low: Vec3 = (-0.35, -0.35, 0.015)
    ee_high: Vec3 = (0.35, 0.35, 0.30)
    cube_half: float = 0.02
    cube_mass: float = 1.0
    reward_success: float = 1000.0
    reward_touch: float = -1000.0
    reward_step: float = -1.0


_WALL = Box(center=(-0.05, -0.1, 0.075), size=(0.02, 0.2, 0.15))
_COLUMN = Box(center=(0.0, 0.08, 0.09), size=(0.05, 0.05, 0.18))

# Physics settings (TaskSpec fields) a task can be built with: ``envs.make(name, physics="fast")``.
# Every preset keeps the 0.04 s control step. ``default`` is what the tasks are tuned and tested
# with. ``lean`` cuts the solver iterations, ``fast`` also takes 2 x 20 ms substeps: Reach (no
# contacts) keeps its oracle success under both, Push does not (the cube is launched), so Push
# needs ``default``. ``python -m bench physics`` measures speed and fidelity per preset.
PHYSICS: dict[str, dict] = {
    "default": {},  # the TaskSpec field defaults above
    "lean": dict(timestep=0.008, substeps=5, solver_iterations=4, ls_iterations=4),
    "fast": dict(timestep=0.02, substeps=2, solver_iterations=4, ls_iterations=4),
}

TASKS: dict[str, TaskSpec] = {
    "ReachWithObstacleV0": TaskSpec(
        name="ReachWithObstacleV0", kind="reach", goal=(-0.15, 0.0, 0.02), obstacles=(_WALL,), start_x=0.15
    ),
    "ReachWithObstacleV1": TaskSpec(
        name="ReachWithObstacleV1", kind="reach", goal=(-0.15, 0.0, 0.02), obstacles=(_WALL, _COLUMN), start_x=0.15
    ),
    "PushWithObstacleV0": TaskSpec(
        name="PushWithObstacleV0",
        kind="push",
        goal=(0.1, 0.0, 0.02),
        obstacles=(Box(center=(-0.11, 0.0, 0.01), size=(0.02, 0.1, 0.02)),),
        start_x=-0.15,
    ),
    "PushWithObstacleV1": TaskSpec(
        name="PushWithObstacleV1",
        kind="push",
        goal=(0.1, 0.0, 0.02),
        obstacles=(
            Box(center=(-0.05, 0.01, 0.01), size=(0.01, 0.1, 0.02)),
            Box(center=(0.05, -0.1, 0.01), size=(0.01, 0.1, 0.02)),
        ),
        start_x=-0.15,
    ),
}
# ReachWithObstacleV0's geometry and rules on the pure-JAX point hand (``sim="point"``): what the
# tests of methods, trainer and sweeps run on, so that they compile no MJX program.
TASKS["PointReachV0"] = dataclasses.replace(TASKS["ReachWithObstacleV0"], name="PointReachV0", sim="point")
