"""Sweeps: a 2 x 2 x 2-seed grid as one compiled program, sharded over 4 host devices
(tests/conftest.py forces 4 CPU devices), equal to the same runs done one by one with
``train.py``'s runner; bad grids are refused. With -m slow: the clfd grid (w x delta_g), one
device vs four, a sweep interrupted (Ctrl-C) or killed (SIGKILL) mid-way resumes bitwise. The
grids train on the point hand (``conftest.POINT``): a sweep's program is the same for every env."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

import train
from clfd_jax.analysis.sweep_report import read_points
from clfd_jax.config import load_config, paper_setting
from clfd_jax.core.grid import GridError, load_grid
from clfd_jax.running import metrics_log, runner, sweep
from conftest import POINT, tiny_overrides

RUN = ["run.total_env_steps=1000", "run.eval_every=250", "run.eval_episodes=4"]
# A 2 x 2 x 2-seed grid per method. The default suite sweeps AWAC (half the compile of clfd: two
# roll-out sites instead of four); the clfd grid over w and delta_g runs the same tests with -m slow.
GRIDS = {
    "awac": {"learner.lam": [0.3, 1.0], "learner.actor_lr": [3e-4, 1e-3], "run.seed": [0, 1]},
    "clfd": {"curriculum.w": [0.5, 0.9], "curriculum.delta_g": [5, 10], "run.seed": [0, 1]},
    # EARLY as the paper protocol runs it: one episode per iteration, a decision after each
    "early": {"early.rho": [0.3, 1.0], "curriculum.demo_budget": [1, 2], "run.seed": [0, 1]},
}
EXTRA = {"early": ["train.episodes_per_iteration=1", "early.pool_size=2"]}
GRID = GRIDS["clfd"]


def write_grid(path, grid=GRID, method="clfd", overrides=None, **extra):
    overrides = tiny_overrides(method, *RUN, *EXTRA.get(method, []), POINT) if overrides is None else overrides
    doc = {"overrides": [*paper_setting("reach_v0", method), *overrides], "grid": grid, **extra}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture(scope="module", params=["awac", *(pytest.param(m, marks=pytest.mark.slow) for m in ("clfd", "early"))])
def sharded(tmp_path_factory, request):
    """The grid's 8 runs over 4 devices, one evaluation point per compiled call."""
    tmp = tmp_path_factory.mktemp("sweep")
    grid = load_grid(write_grid(tmp / "tiny.yaml", GRIDS[request.param], request.param))
    summary = sweep.run_sweep(grid, tmp / "sweeps", n_devices=4, segment_points=1, progress=False)
    return grid, summary, tmp


def test_grid_runs_as_one_program_on_four_devices(sharded):
    grid, summary, _ = sharded
    plan = summary["plan"]
    assert (plan["runs"], plan["devices"], plan["batches"], plan["batch"]) == (8, 4, 1, 8)
    out = summary["out_dir"]
    points = read_points(pathlib.Path(out))
    (k1, v1), (k2, v2), (k3, v3) = grid.axes
    assert [(p[k1], p[k2], p[k3]) for p in points] == [(a, b, c) for a in v1 for b in v2 for c in v3]
    for p in points:
        assert p["env_steps_curve"][0] == 0 and p["env_steps"] >= 1000 and len(p["success_curve"]) >= 2
        assert p["diverged_at_step"] is None, p["name"]
    for name in ("table.csv", "table.md", f"{k1.split('.')[1]}.png", f"{k2.split('.')[1]}.png", "curves.png",
                 "summary.json"):
        assert (pathlib.Path(out) / name).stat().st_size > 0
    rows = summary["table"].strip().splitlines()[2:]
    assert len(rows) == len(v1) * len(v2) and all(r.split("|")[3].strip() == "2" for r in rows)  # settings x 2 seeds


def test_points_equal_the_runs_done_one_by_one(sharded, tmp_path):
    """Each point against ``runner.run`` (the host loop of ``train.py``) with the point's config:
    the same iterations (env steps at every evaluation), the same evaluations, the same queries."""
    grid, summary, _ = sharded
    points = read_points(pathlib.Path(summary["out_dir"]))
    trainer = None
    for point, rec in zip(grid.points(), points):
        cfg = load_config(grid.config,
                          [*grid.point_overrides(point), f"run.out_dir={tmp_path}", f"run.name={rec['name']}"])
        trainer = runner.Trainer(cfg) if trainer is None else trainer
        single = runner.run(cfg, progress=False, trainer=trainer)
        evals = metrics_log.read(tmp_path / rec["name"] / "metrics.jsonl", "eval")
        assert [e["env_steps"] for e in evals] == rec["env_steps_curve"], rec["name"]
        np.testing.assert_allclose([e["success_rate"] for e in evals], rec["success_curve"], atol=1e-6,
                                   err_msg=rec["name"])
        np.testing.assert_allclose([e["eval_length"] for e in evals], rec["eval_length_curve"], rtol=1e-6)
        if "queries" in single:  # the active methods: the same number of queries
            assert int(rec["last_iteration"]["n_queried"]) == len(single["queries"])
        if "curriculum_eval_steps_curve" in rec:  # clfd: its evaluation steps as of each evaluation
            trains = metrics_log.read(tmp_path / rec["name"] / "metrics.jsonl", "train")
            as_of = [max([t["curriculum_eval_steps"] for t in trains if t["env_steps"] <= e["env_steps"]], default=0)
                     for e in evals]
            assert as_of == rec["curriculum_eval_steps_curve"], rec["name"]


def test_clfd_points_carry_their_curriculum_evaluation_steps():
    """A clfd point keeps its cumulative evaluation steps per evaluation (repeats dropped, as for
    the curves), so its curve can be read without them; other methods' points have no such key."""
    from types import SimpleNamespace

    fake = SimpleNamespace(targets=[0, 1000, 2000, 3000], points=[{"run.seed": 0}])
    rows = {"env_steps": np.array([[0, 1500, 1500, 3100]]), "success_rate": np.zeros((1, 4)),
            "eval_length": np.full((1, 4), 50.0), "iter/first_nonfinite_update": np.full((1, 4), -1)}
    assert "curriculum_eval_steps_curve" not in sweep._point_records(fake, rows)[0]
    rows["iter/curriculum_eval_steps"] = np.array([[0, 600, 600, 900]])
    assert sweep._point_records(fake, rows)[0]["curriculum_eval_steps_curve"] == [0, 600, 900]


def test_points_are_strict_json_with_undefined_values_as_null(tmp_path):
    """A metric that is NaN by design in the last iteration (clfd's ``selected_success`` when no
    candidate was selected) is written as null, so points.jsonl is JSON any reader takes."""
    from types import SimpleNamespace

    from clfd_jax.analysis import sweep_report

    fake = SimpleNamespace(targets=[0, 1000], points=[{"run.seed": 0}])
    rows = {"env_steps": np.array([[0, 1100]]), "success_rate": np.zeros((1, 2)), "eval_length": np.full((1, 2), 50.0),
            "iter/first_nonfinite_update": np.full((1, 2), -1), "iter/selected_success": np.array([[0.5, np.nan]])}
    point, = sweep._point_records(fake, rows)
    assert point["last_iteration"]["selected_success"] is None
    sweep_report.write_points(tmp_path, [point])
    json.loads((tmp_path / "points.jsonl").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in points.jsonl"))


def test_a_run_whose_losses_became_nan_is_flagged(tmp_path):
    """A diverged run cannot stop inside its batch; its point and the table say where it diverged."""
    from types import SimpleNamespace

    from clfd_jax.analysis import sweep_report

    fake = SimpleNamespace(targets=[0, 1000, 2000, 3000, 4000], points=[{"run.seed": 0}, {"run.seed": 1}])
    # Point 2000 was jumped over by the iteration that reached 2100 and fell in a segment of its
    # own: that repeat, like the step-0 row, precedes any iteration and holds no update (-1). The
    # healthy run's `finite` is a hair below 1 as a GPU's approximate division left it (H100: 300 /
    # 300 = 0.99999994) with no non-finite update: not a divergence.
    steps = np.array([[0, 1100, 2100, 2100, 3100]] * 2)
    rows = {"env_steps": steps, "success_rate": np.array([[0.0, 0.5, 1.0, 1.0, 1.0], [0.0, 0.5, 0.0, 0.0, 0.0]]),
            "eval_length": np.full((2, 5), 50.0),
            "iter/finite": np.array([[1.0, 1, np.float32(0.99999994), 1, 1], [1.0, 1, 0.5, 0.5, 0]]),
            "iter/first_nonfinite_update": np.array([[-1, -1, -1, -1, -1], [-1, -1, 17, -1, 0]])}
    healthy, diverged = sweep._point_records(fake, rows)
    assert healthy["diverged_at_step"] is None
    assert diverged["diverged_at_step"] == 2100
    table = sweep_report.write_tables(tmp_path, SimpleNamespace(axes=(("run.seed", (0, 1)),)), [healthy, diverged])
    assert table.splitlines()[0].endswith("| diverged |") and table.splitlines()[2].endswith("| 1 |")


@pytest.mark.slow  # (a second compile, ~2.5 min): the one-by-one test already compares the sharded sweep
def test_sharding_over_four_devices_gives_the_numbers_of_one_device(sharded, tmp_path):
    grid, summary, _ = sharded
    one = sweep.run_sweep(grid, tmp_path, n_devices=1, segment_points=1, progress=False)
    assert one["plan"]["devices"] == 1
    a = read_points(pathlib.Path(summary["out_dir"]))
    b = read_points(pathlib.Path(one["out_dir"]))
    for pa, pb in zip(a, b):
        assert pa["env_steps_curve"] == pb["env_steps_curve"] and pa["success_curve"] == pb["success_curve"], pa["name"]
        for k, v in pa["last_iteration"].items():
            w = pb["last_iteration"][k]
            if v is None or w is None:  # undefined (NaN) in the run's last iteration: on both sides
                assert v == w, f"{pa['name']} {k}"
            else:
                np.testing.assert_allclose(v, w, rtol=1e-4, atol=1e-4, err_msg=f"{pa['name']} {k}")


@pytest.mark.slow  # (~1.5 min: the program is traced again)
def test_an_interrupted_sweep_resumes_to_the_same_results(sharded, tmp_path):
    """Ctrl-C after two of the five segments, then ``train.py --resume``: bitwise the same points."""
    grid, summary, _ = sharded
    calls = {"n": 0}
    real = sweep.Sweep.run_segment

    def interrupted(self, *args):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(self, *args)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sweep.Sweep, "run_segment", interrupted)
        with pytest.raises(KeyboardInterrupt):
            sweep.run_sweep(grid, tmp_path, n_devices=4, segment_points=1, progress=False)
    out = tmp_path / "tiny"
    assert not (out / "summary.json").exists()
    # A changed key the method reads is refused by name; one it does not read, missing from the
    # saved sweep.yaml (a key added to the schema since), is no change.
    record = yaml.safe_load((out / "sweep.yaml").read_text())
    changed = {**record, "static_config": {**record["static_config"],
                                           "learner": {**record["static_config"]["learner"], "discount": 0.5}}}
    (out / "sweep.yaml").write_text(yaml.safe_dump(changed, sort_keys=False))
    with pytest.raises(runner.ResumeError, match=r"learner\.discount: 0\.5 -> 0\.99"):
        sweep.run_sweep(grid, tmp_path, n_devices=4, segment_points=1, progress=False, resume=True)
    del record["static_config"]["ddpgfd_bc"]["lambda1"]
    (out / "sweep.yaml").write_text(yaml.safe_dump(record, sort_keys=False))
    assert train.main(["--resume", str(out), "--no-progress"]) == 0
    assert read_points(out) == read_points(pathlib.Path(summary["out_dir"]))


@pytest.mark.slow  # (~2.5 min: a subprocess traces the program again)
def test_a_killed_sweep_resumes_to_the_same_results(sharded, tmp_path):
    """SIGKILL while the sweep runs (after its first checkpoint), then ``train.py --resume``."""
    grid, summary, tmp = sharded
    cmd = [sys.executable, "train.py", "sweep", "--grid", str(tmp / "tiny.yaml"), "--devices", "4",
           "--segment-points", "1", "--out-dir", str(tmp_path), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=os.environ.copy())
    ckpts = tmp_path / "tiny" / "checkpoints"
    deadline = time.time() + 600
    while time.time() < deadline and proc.poll() is None:
        if ckpts.is_dir() and any(p.name.isdigit() for p in ckpts.iterdir()):
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.stderr.read().decode()[-3000:]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "tiny" / "summary.json").exists()  # it did not finish
    assert train.main(["--resume", str(tmp_path / "tiny"), "--no-progress"]) == 0
    resumed = read_points(tmp_path / "tiny")
    whole = read_points(pathlib.Path(summary["out_dir"]))
    assert [p["success_curve"] for p in resumed] == [p["success_curve"] for p in whole]
    assert [p["env_steps_curve"] for p in resumed] == [p["env_steps_curve"] for p in whole]
    assert [p["last_iteration"] for p in resumed] == [p["last_iteration"] for p in whole]  # bitwise: same program


@pytest.mark.parametrize("path", sorted(pathlib.Path("configs/sweeps").glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_grids_load(path):
    grid = load_grid(path)
    assert len(grid.points()) > 1


def test_a_grid_without_a_config_file_is_the_defaults_with_its_overrides(tmp_path, capsys):
    """The task and method of a grid are overrides (the file's, or ``train.py sweep --task --method``)."""
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump({"overrides": ["method.name=clfd"], "grid": {"curriculum.w": [0.5, 0.7]}}))
    grid = load_grid(path)
    assert grid.config is None and grid.configs[0] == load_config(None, ["method.name=clfd", "curriculum.w=0.5"])
    assert load_grid(path, overrides=tuple(paper_setting("push_v0"))).configs[1].env.task == "PushWithObstacleV0"
    assert train.main(["sweep", "--grid", str(path), "--task", "bogus"]) == 2
    assert "unknown task 'bogus'" in capsys.readouterr().err
    path.write_text(yaml.safe_dump({"config": ["x.yaml"], "grid": {"run.seed": [0, 1]}}))
    with pytest.raises(GridError, match="`config` must be the path of a run config file"):
        load_grid(path)


@pytest.mark.parametrize("grid, message", [
    ({"learner.batch_size": [16, 32]}, "cannot be swept in one compiled program"),
    ({"curriculum.w": []}, "non-empty list"),
    ({"curriculum.w": [0.5, 0.5]}, "repeats a value"),
    ({"curriculum.w": [0.5, 1.5]}, "curriculum.w must be in"),
    ({}, "at least one key"),
])
def test_bad_grids_are_refused_with_the_reason(tmp_path, grid, message):
    with pytest.raises(GridError, match=message):
        load_grid(write_grid(tmp_path / "g.yaml", grid))


def test_a_knob_the_method_does_not_read_is_refused(tmp_path):
    with pytest.raises(GridError, match=r"early\.rho .*is not read by a run of method 'clfd'.*method\.name=early"):
        load_grid(write_grid(tmp_path / "g.yaml", {"early.rho": [0.3, 0.5]}))


def test_a_human_demonstrator_cannot_be_swept(tmp_path):
    grid = load_grid(write_grid(tmp_path / "g.yaml", {"curriculum.w": [0.5, 0.7]},
                                overrides=tiny_overrides("clfd", *RUN, "demonstrator=human")))
    with pytest.raises(GridError, match="human"):
        sweep.Sweep(grid)


def test_an_override_of_a_swept_key_is_refused(tmp_path, capsys):
    path = write_grid(tmp_path / "g.yaml", {"curriculum.w": [0.5, 0.7]})
    assert train.main(["sweep", "--grid", str(path), "curriculum.w=0.6"]) == 2
    err = capsys.readouterr().err
    assert "'curriculum.w=0.6' on the command line sets curriculum.w, which the grid sweeps over [0.5, 0.7]" in err
    with pytest.raises(GridError, match="the grid file's overrides"):
        load_grid(write_grid(tmp_path / "h.yaml", {"curriculum.w": [0.5, 0.7]}, overrides=["curriculum.w=0.6"]))


def test_train_py_sweep_reports_errors(tmp_path, capsys):
    assert train.main(["sweep", "--grid", str(tmp_path / "missing.yaml")]) == 2
    assert "not found" in capsys.readouterr().err
    assert train.main(["sweep", "--grid", str(write_grid(tmp_path / "g.yaml", {"env.task": ["reach_v1"]}))]) == 2
    assert "sweepable keys" in capsys.readouterr().err
    assert train.main(["--resume", str(tmp_path), "x.y=1"]) != 0


def test_a_grid_built_for_several_methods_applies_each_override_where_it_is_read():
    """A comparison builds one grid per method with the same overrides (``reproduce``): each point
    takes those its method reads; a grid file is checked like a single run (above)."""
    from clfd_jax.core.grid import Grid

    shared = ("early.pool_size=2", "learner.batch_size=8")
    awac, early = (Grid(name=m, config=None, overrides=(*paper_setting("reach_v0", m), *shared),
                        axes=(("run.seed", (0, 1)),)) for m in ("awac", "early"))
    assert awac.point_overrides({"run.seed": 1}) == [*paper_setting("reach_v0", "awac"), "learner.batch_size=8",
                                                     "run.seed=1"]
    assert early.point_overrides({"run.seed": 1}) == [*paper_setting("reach_v0", "early"), *shared, "run.seed=1"]
    assert (awac.static_config().learner.batch_size, early.static_config().early.pool_size) == (8, 2)
