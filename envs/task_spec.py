"""A task's parameters as a frozen dataclass, and the physics presets it can be built with.

Coordinates in metres, table top at z = 0, x toward the far side. Boxes are (centre, full size).
``envs.make(name, **overrides)`` replaces any of these fields; a task's values are its entry in
``envs/tasks.py``, its kind's rules its env class.
"""

from __future__ import annotations

import dataclasses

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
    goal: Vec3
    obstacles: tuple[Box, ...]
    # Start line of the task's own start distribution rho_0: the moving object (EE for Reach,
    # cube for Push) at x = start_x, y ~ U[-start_half_width, start_half_width], z = start_z.
    start_x: float
    start_half_width: float = 0.15
    start_z: float = 0.02
    # Push only: where the EE starts in rho_0 (panda-gym's neutral pose in these coordinates).
    ee_neutral: Vec3 = (0.038, 0.0, 0.197)
    # Push only: up to this turn (rad) from behind the cube to the pre-push pose, the oracle's low
    # hand circles the cube to it instead of lifting over the cube (0: it always lifts).
    push_orbit: float = 0.0
    horizon: int = 120
    success_radius: float = 0.05
    action_scale: float = 0.05  # metres of EE displacement per unit action per control step
    timestep: float = 0.008  # physics timestep [s]
    substeps: int = 5  # physics steps per control step: 5 x 8 ms = 0.04 s
    solver_iterations: int = 10  # MuJoCo's constraint-solver iterations per physics step
    ls_iterations: int = 10  # and line-search iterations per solver iteration
    solver: str = "newton"  # MuJoCo's constraint solver: "newton" (a Cholesky per step) or "cg"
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


# Physics settings (TaskSpec fields) a task can be built with: ``envs.make(name, physics="fast")``.
# Every preset keeps the 0.04 s control step. ``default`` is what the tasks are tuned and tested
# with. ``lean`` cuts the solver iterations, ``fast`` also takes 2 x 20 ms substeps: Reach (no
# contacts) keeps its oracle success under both, Push does not (the cube is launched), so Push
# needs ``default``. ``cg`` keeps ``default``'s steps with MuJoCo's CG solver, which factorises
# nothing: on an H200 it gains Reach 8 % and halves Push's speed, so it stays an option.
# ``python -m bench physics`` measures speed and fidelity per preset.
PHYSICS: dict[str, dict] = {
    "default": {},  # the TaskSpec field defaults above
    "lean": dict(timestep=0.008, substeps=5, solver_iterations=4, ls_iterations=4),
    "fast": dict(timestep=0.02, substeps=2, solver_iterations=4, ls_iterations=4),
    "cg": dict(solver="cg"),
}
