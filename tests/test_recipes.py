"""The "How to add" recipes of docs/ARCHITECTURE.md, followed in this process: a toy task (an env
spec, its task record, its config files) and a toy method (a class, its registry line, its config
file), then the comparison commands on them. A recipe that needs a step it does not name fails here."""

from __future__ import annotations

import dataclasses

import pytest

import envs
from clfd_jax import claims, compare, methods, reproduce, tasks
from clfd_jax.methods.offline import OfflineDemos
from tests.conftest import TINY, TINY_METHOD


class Toy(OfflineDemos):
    """AWAC from pool demos given up front, under a name of its own: the smallest new method."""
    name = "toy"
    baseline = False


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The toy task ``toy`` (PointReachV0's geometry, 30-step episodes) and method ``toy``, each
    added the documented way; everything is undone after the test."""
    monkeypatch.setitem(envs.TASKS, "ToyReach", dataclasses.replace(envs.TASKS["PointReachV0"], name="ToyReach", horizon=30))
    monkeypatch.setitem(methods.REGISTRY, Toy.name, Toy)
    monkeypatch.setitem(tasks.TASKS, "toy", tasks.Task("toy", "ToyReach", budget=300, checkpoints=(100, 200),
                                                       paper={"toy": "~50 %"}, configs=tmp_path / "configs" / "toy"))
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
