"""Builds a task's MuJoCo model: the shared table + hand scene plus the task's own geometry."""

from __future__ import annotations

import pathlib

import mujoco

from envs.tasks import TaskSpec

ASSETS = pathlib.Path(__file__).parent / "assets"
HAND_GEOMS = ("palm", "finger_left", "finger_right")


def build_model(spec: TaskSpec) -> mujoco.MjModel:
    """Table + hand from ``assets/scene.xml``; obstacles (visual only), goal marker and cube added here.

    Obstacles get contype = conaffinity = 0: they never enter MJX collision detection, and the
    env detects touches analytically (envs/geometry.py).
    """
    mj = mujoco.MjSpec.from_file(str(ASSETS / "scene.xml"))
    mj.option.timestep = spec.timestep
    mj.option.iterations = spec.solver_iterations
    mj.option.ls_iterations = spec.ls_iterations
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
    if spec.kind == "push":
        cube = world.add_body(name="cube", pos=[spec.start_x, 0.0, spec.cube_half])
        cube.add_freejoint(name="cube")
        cube.add_geom(
            name="cube", type=mujoco.mjtGeom.mjGEOM_BOX, size=[spec.cube_half] * 3, mass=spec.cube_mass,
            rgba=[0.2, 0.4, 0.9, 1.0], contype=1, conaffinity=3,
            # MuJoCo takes the larger friction of a pair: cube-table 0.5 (the table's), cube-finger
            # 0.1, so a push acts along the contact normal and does not drag the cube sideways.
            friction=[0.1, 0.005, 0.0001],
        )
    return mj.compile()
