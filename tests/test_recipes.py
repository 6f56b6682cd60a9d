"""The "How to add" recipes of docs/ARCHITECTURE.md, followed in this process: a toy task (its
registry entry, its config files), a toy method (a class, its registry line, its config file),
then the comparison commands on them; a new kind of task (one class and its registry entry) run
by ``train.py``. A recipe that needs a step it does not name fails here."""

from __future__ import annotations

import dataclasses
import json

import jax.numpy as jnp
import numpy as np
import pytest

import envs
import train
from clfd_jax import claims, compare, methods, reproduce
from clfd_jax.config import load_config
from clfd_jax.human import protocol
from clfd_jax.methods.clfd import CLfD
from clfd_jax.methods.offline import OfflineDemos
from envs import oracle, tasks
from envs.base import ObstacleEnv
from envs.point import PointHand, PointReach
from envs.task_spec import TaskSpec
from tests.conftest import TINY, TINY_METHOD


class Toy(OfflineDemos):
    """AWAC from pool demos given up front, under a name of its own: the smallest new method."""
    name = "toy"
    baseline = False


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The toy task ``toy`` (PointReachV0's geometry, 30-step episodes) and method ``toy``, each
    added the documented way; everything is undone after the test."""
    spec = dataclasses.replace(tasks.TASKS["point_reach_v0"].spec, name="ToyReach", horizon=30)
    monkeypatch.setitem(tasks.TASKS, "toy", tasks.Task("toy", PointReach, spec, budget=300, checkpoints=(100, 200),
                                                       paper={"toy": "~50 %"}, configs=tmp_path / "configs" / "toy"))
    monkeypatch.setitem(methods.REGISTRY, Toy.name, Toy)
    folder = tmp_path / "configs" / "toy"
    folder.mkdir(parents=True)
    # its 30-step episodes need a demonstrator faster than the human-like pace
    (folder / "toy.yaml").write_text("env:\n  task: ToyReach\nmethod:\n  name: toy\ndemos:\n  speed: 0.5\n")
    return tmp_path


RUN = [*TINY, *TINY_METHOD["awac"], "run.eval_every=100", "run.eval_episodes=2", "run.checkpoint_every=100000"]


def test_a_new_task_and_method_run_through_compare_and_reproduce(toy):
    table = compare.main(["--task", "toy", "--seeds", "1", "--methods", "toy", "--out", str(toy / "compare"),
                          "--no-progress", "run.total_env_steps=200", *RUN])
    assert "| toy |" in table and (toy / "compare" / "toy.json").is_file()

    args = ["--tasks", "toy", "--methods", "toy", "--seeds", "2", "--budget", "toy=300", "--out", str(toy / "sweeps"),
            "--docs", str(toy / "docs"), "--no-progress", *RUN]
    ran = reproduce.main(args)
    again = reproduce.main([*args, "--report-only"])
    assert again == ran
    row = next(line for line in again.splitlines() if line.startswith("| ToyReach | toy |"))
    assert row.rstrip().endswith("| ~50 % |")  # the task record's paper column
    assert " 2 | " in row  # its 2 seeds


def test_a_method_is_a_baseline_only_if_it_says_so(toy):
    assert Toy.name not in claims.BASELINES
    assert set(claims.BASELINES) == {name for name, m in methods.REGISTRY.items() if m.baseline}
    assert "clfd" not in claims.BASELINES


def test_tasks_and_methods_are_refused_by_name_when_not_added():
    with pytest.raises(SystemExit, match="unknown"):
        reproduce.main(["--tasks", "toy", "--report-only"])
    with pytest.raises(SystemExit):
        compare.main(["--task", "toy"])


class Straight(PointHand, ObstacleEnv):
    """A new kind of task, in one class: the hand flies straight to the goal and touches nothing.
    Observation (7): EE position, time feature 1 - t/T, goal. Start vector (3): EE position. On
    the point simulator (``PointHand``), so its programs compile in seconds."""

    start_size, time_index, _obs_size, ee_slice = 3, 3, 7, slice(0, 3)
    human_speed, human_noise_share, curriculum_radius = 0.5, 0.2, 0.04

    def qpos_from_start(self, start):
        return start

    def start_of(self, qpos):
        return qpos[:3]

    def _obs(self, pipeline_state, steps):
        return jnp.concatenate([pipeline_state.qpos, self._time_feature(steps), self.goal])

    def _touching(self, pipeline_state, margin=0.0):
        return jnp.zeros((), bool)

    def is_valid_start(self, start):
        return self.in_start_area(start[:2])

    def start_line(self, y):
        return jnp.stack([jnp.asarray(self.spec.start_x), y, jnp.asarray(self.spec.start_z)]).astype(jnp.float32)

    def area_start(self, xy, key):
        return jnp.concatenate([xy, jnp.array([self.spec.start_z])])

    def oracle_action(self, env_state):
        ee = self.state_of(env_state.pipeline_state)
        return oracle.toward(self, self.goal, ee), jnp.asarray(jnp.inf)  # nothing to keep clear of


@pytest.fixture
def straight(monkeypatch):
    """The kind ``Straight`` and one task of it, ``straight``, added the documented way."""
    spec = TaskSpec(name="StraightV0", goal=(-0.15, 0.0, 0.02), obstacles=(), start_x=0.15, horizon=30)
    monkeypatch.setitem(tasks.TASKS, "straight", tasks.Task("straight", Straight, spec, budget=100, checkpoints=(50,)))


def test_a_new_kind_of_task_runs_through_train_py(straight, tmp_path, capsys):
    """clfd on it: its oracle builds the demo pool and the base demo, its radius sizes the
    curriculum's disks, the protocol evaluates it; the teacher's page and the tools read it too."""
    env = envs.make("straight")
    assert isinstance(env, Straight) and envs.make("StraightV0").spec == env.spec
    assert oracle.human_like(env) == (0.1, 0.5) and env.observation_size == 7
    assert protocol.scene_of(env)["start_parts"] == {"hand": 0}
    assert env.page_view(np.array([0.1, 0.2, 0.3], np.float32)) == {"ee": [0.1, 0.2, 0.3]}

    args = ["--config", "configs/defaults.yaml", "env.task=straight", "method.name=clfd", *TINY, *TINY_METHOD["clfd"],
            "run.total_env_steps=100", "run.eval_every=50", "run.eval_episodes=2", f"run.out_dir={tmp_path}"]
    cfg = load_config(args[1], args[2:])
    assert cfg.env.task == "StraightV0" and float(CLfD(cfg, env).hparams().radius) == pytest.approx(0.04)
    assert train.main(args) == 0, capsys.readouterr().err
    summary = json.loads((tmp_path / "straight_clfd_s0" / "summary.json").read_text())
    assert summary["env_steps"] >= 100 and summary["base_length"] > 0


@pytest.mark.parametrize("task", tasks.paper_tasks())
def test_a_task_s_record_names_its_config_without_a_file(task):
    """``env.task=<short> method.name=<method>`` over the defaults is the task x method file."""
    for path in sorted(tasks.TASKS[task].config_dir.glob("*.yaml")):
        named = load_config(None, [f"env.task={task}", f"method.name={path.stem}"])
        assert named == load_config(path), path
