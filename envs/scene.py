"""Builds a task's MuJoCo model: the shared table + hand scene plus the task's own geometry."""

from __future__ import annotations

import pathlib
from typing import Callable

import mujoco

from envs.task_spec import TaskSpec

ASSETS = pathlib.Path(__file__).parent / "assets"
HAND_GEOMS = ("palm", "finger_left", "finger_right")


# TaskSpec.solver -> MuJoCo's constraint solver (the two MJX implements).
SOLVERS = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG}


def build_model(spec: TaskSpec, add_bodies: Callable[[mujoco.MjsBody], None]) -> mujoco.MjModel:
    """Table + hand from ``assets/scene.xml``; obstacles (visual only) and goal marker added here, then
    the kind's own bodies (``add_bodies(world)``: Push's cube).

    Obstacles get contype = conaffinity = 0: they never enter MJX collision detection, and the
    env detects touches analytically (envs/geometry.py).
    """
    mj = mujoco.MjSpec.from_file(str(ASSETS / "scene.xml"))
    mj.option.timestep = spec.timestep
    mj.option.iterations = spec.solver_iterations
    mj.option.ls_iterations = spec.ls_iterations
    if spec.solver not in SOLVERS:
        raise ValueError(f"unknown solver {spec.solver!r}; valid solvers (MJX's): {', '.join(SOLVERS)}")
    mj.option.solver = SOLVERS[spec.solver]
    world = mj.worldbody
    for i, box in enumerate(spec.obstacles):
        world.add_geom(
            name=f"obstacle_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=box.center,
            size=box.half,
            rgba=[0.85, 0.2, 0.2, 0.6],
            contype=0,
            conaffinity=0,
        )
    world.add_site(
        name="goal", type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=spec.goal, size=[spec.success_radius] * 3,
        rgba=[0.2, 0.8, 0.2, 0.25],
    )
    add_bodies(world)
    return mj.compile()
