"""The tasks a run, a comparison and the paper's reproduction may name: one record each.

    tasks.TASKS["reach_v0"].env        # "ReachWithObstacleV0", the env ``envs.make`` builds
    tasks.TASKS["reach_v0"].budget     # 100_000 env steps in ``reproduce``
    tasks.register(Task("toy", "PointReachV0", budget=2_000, checkpoints=(500, 1_000)))

A task's short name names its config folder (``configs/<short>/<method>.yaml``, or ``configs``
given), the ``--task`` / ``--tasks`` of the commands and the runs' folders. Every command reads
this one table, so a new task is one ``register`` call (or one entry below) beside its env and
its config files.

This module imports nothing of the project: the config schema and every command above it read it.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Mapping

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[1] / "configs"


@dataclasses.dataclass(frozen=True)
class Task:
    short: str  # config folder, CLI and run-folder name
    env: str  # the env's name (``envs.names()``)
    budget: int  # env-step budget of the reproduction's sweeps
    checkpoints: tuple[int, ...]  # env steps at which the reproduction's table reads the mean success
    paper: Mapping[str, str] = dataclasses.field(default_factory=dict)  # method -> the paper's result, quoted, never used
    in_paper: bool = False  # one of the paper's tasks: ``reproduce`` runs it by default
    configs: pathlib.Path | None = None  # the folder of its method files; None: configs/<short>

    @property
    def config_dir(self) -> pathlib.Path:
        return self.configs if self.configs is not None else CONFIG_DIR / self.short

    def config(self, method: str) -> pathlib.Path:
        """The task x method config file."""
        return self.config_dir / f"{method}.yaml"


# The paper's four tasks. Budgets: the paper gives none; EARLY converges at ~70k on ReachV0,
# which with the 10k-step convergence window needs >= 80k; the authors' task code runs 0.7M
# (1M commented out) env steps for push tasks. Checkpoints: how fast, where all methods end at
# 1.00. The paper's results are its text's and Fig. 4's (10 seeds): final success and, where
# given, the env step of convergence.
TASKS: dict[str, Task] = {t.short: t for t in (
    Task("reach_v0", "ReachWithObstacleV0", 100_000, (20_000, 50_000), in_paper=True, paper=(
        {"clfd": "100 % (~22k)", "early": "100 % (~70k)", "awac": "~40 %", "ddpgfd_bc": "~0 %"})),
    Task("reach_v1", "ReachWithObstacleV1", 100_000, (20_000, 50_000), in_paper=True, paper=(
        {"clfd": "100 %", "early": "fails", "awac": "fails", "ddpgfd_bc": "fails"})),
    Task("push_v0", "PushWithObstacleV0", 1_000_000, (100_000, 500_000), in_paper=True, paper=(
        {"clfd": "100 %", "early": "~40 %", "awac": "~30 %", "ddpgfd_bc": "~5 %"})),
    Task("push_v1", "PushWithObstacleV1", 1_000_000, (100_000, 500_000), in_paper=True, paper=(
        {"clfd": "> 90 %", "early": "~40 %", "awac": "~70 %", "ddpgfd_bc": "fails"})),
)}


def register(task: Task) -> Task:
    """Adds ``task`` to ``TASKS`` (a short or env name already taken by another task is refused)."""
    for other in TASKS.values():
        if other.short != task.short and other.env == task.env:
            raise ValueError(f"env {task.env!r} already has the short name {other.short!r}")
    TASKS[task.short] = task
    return task


def short_name(env: str) -> str:
    """The short name of the task whose env is ``env`` (``env`` itself for an env with no record)."""
    return next((t.short for t in TASKS.values() if t.env == env), env)


def paper_tasks() -> list[str]:
    """The short names of the paper's tasks, in the paper's order."""
    return [t.short for t in TASKS.values() if t.in_paper]


__all__ = ["CONFIG_DIR", "TASKS", "Task", "paper_tasks", "register", "short_name"]
