"""The reproduction command's argument checks and its side-by-side table (no training here: the
sweeps it runs are tested in test_sweep.py)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from clfd_jax import reproduce
from clfd_jax.core.grid import Grid
from clfd_jax.running import other_protocol
from envs import tasks

STEPS = list(range(0, 60_001, 1000))


def _points(finals, diverged=()):
    """Curves at 0 until 20k env steps, then at their final success (so 1.0 converges at 20k)."""
    return [{"run.seed": i, "final_success": f, "best_success": f, "env_steps": 60_000, "env_steps_curve": STEPS,
             "success_curve": [0.0 if t < 20_000 else f for t in STEPS], "last_iteration": {},
             "diverged_at_step": 25_000 if i in diverged else None} for i, f in enumerate(finals)]


def test_side_by_side_puts_our_numbers_next_to_the_papers():
    grid = Grid(name="reach_v0_clfd", config=None, overrides=("env.task=reach_v0", "method.name=clfd"),
                axes=(("run.seed", (0, 1, 2)),))
    rec = reproduce.seed_record(_points([1.0, 1.0, 0.0], diverged={2}), grid, {})
    table = reproduce.side_by_side({("reach_v0", "clfd"): rec}, not_run=[("reach_v0", "awac")])
    rows = [[c.strip() for c in line.split("|")[1:-1]] for line in table.strip().splitlines()[2:]]
    # the unfinished sweep first (awac precedes clfd in METHODS), saying so
    assert rows[0][:4] == ["ReachWithObstacleV0", "awac", "paper", "not run yet"]
    # no protocol changes clfd's config: its row holds for both
    assert rows[1] == ["ReachWithObstacleV0", "clfd", "paper = shared", "3", "0.67 ± 0.47", "2/3", "20,000",
                       "2/3", "20,000",
                       "0.67 (20k), 0.67 (50k)", "1", tasks.TASKS["reach_v0"].paper["clfd"]]


def test_clfd_is_also_tabled_on_an_axis_of_training_steps_only():
    grid = Grid(name="reach_v0_clfd", config=None, overrides=("env.task=reach_v0", "method.name=clfd"),
                axes=(("run.seed", (0,)),))
    (point,) = _points([1.0])
    # 8k of the first 20k env steps were curriculum evaluation, none after
    point["curriculum_eval_steps_curve"] = [min(2 * t // 5, 8_000) for t in STEPS]
    rec = reproduce.seed_record([point], grid, {})
    shifted = reproduce.training_axis(rec)["seeds"]["0"]
    assert shifted["first_step_at_0.95"] == 12_000 and shifted["env_steps"] == 52_000
    assert rec["seeds"]["0"]["first_step_at_0.95"] == 20_000  # the counted axis is left as it was
    table = reproduce.side_by_side(reproduce.with_training_axis({("reach_v0", "clfd"): rec}))
    rows = [[c.strip() for c in line.split("|")[1:-1]] for line in table.strip().splitlines()[2:]]
    assert [r[1] for r in rows] == ["clfd", reproduce.TRAINING_AXIS] and rows[1][8] == "12,000"
    # a record without the evaluation steps (the other methods) gets no such row
    assert reproduce.training_axis(reproduce.seed_record(_points([1.0]), grid, {})) is None


def _finished_sweep(out, name, finals):
    """A sweep folder as ``sweep.run_sweep`` leaves it: points and a summary."""
    folder = out / name
    folder.mkdir(parents=True)
    (folder / "points.jsonl").write_text("".join(json.dumps(p) + "\n" for p in _points(finals)))
    (folder / "summary.json").write_text(json.dumps({"wall_s": 1.0, "plan": {"compile_s": 2.0, "device": "cpu"}}))


def test_report_only_tables_the_finished_sweeps_and_runs_nothing(tmp_path):
    out, docs = tmp_path / "r", tmp_path / "d"
    _finished_sweep(out, "reach_v0_awac", [1.0, 0.5])
    table = reproduce.main(["--report-only", "--tasks", "reach_v0,reach_v1", "--seeds", "2", "--no-progress",
                            "--out", str(out), "--docs", str(docs)])
    rows = {tuple(c.strip() for c in line.split("|")[1:5]) for line in table.strip().splitlines()[2:]}
    assert ("ReachWithObstacleV0", "awac", "paper", "2") in rows
    assert ("ReachWithObstacleV1", "clfd", "paper", "not run yet") in rows and len(rows) == 8
    assert (docs / "reproduction.md").read_text().startswith("Protocol: paper; budget axis: all.")
    assert (docs / "reproduction.png").is_file()
    assert sorted(p.name for p in out.iterdir()) == ["reach_v0_awac"]  # no sweep was started


def test_report_only_without_a_finished_sweep_says_so(tmp_path):
    with pytest.raises(SystemExit, match="found no finished sweep"):
        reproduce.main(["--report-only", "--out", str(tmp_path / "r"), "--docs", str(tmp_path / "d")])


@pytest.mark.parametrize("argv, message", [
    (["--tasks", "reach_v9"], "unknown ['reach_v9']"),
    (["--methods", "sac"], "unknown ['sac']"),
    (["--budget", "reach_v0=lots"], "must look like reach_v0=60000"),
    (["--jobs", "0"], "--jobs must be >= 1"),
    (["--compile-ahead", "-1"], "--compile-ahead must be >= 0"),
])
def test_bad_arguments_are_refused_with_the_reason(argv, message, tmp_path):
    with pytest.raises(SystemExit) as e:
        reproduce.main([*argv, "--out", str(tmp_path / "r"), "--docs", str(tmp_path / "d")])
    assert message in str(e.value)


@pytest.mark.slow
def test_compiling_ahead_in_threads_gives_the_same_results(tmp_path):
    """Two sweeps, the second compiled in a thread while the first runs, against both in turn."""
    common = ["--tasks", "reach_v0", "--methods", "awac,early", "--seeds", "1", "--budget", "reach_v0=400",
              "--no-progress", "run.eval_every=200", "run.eval_episodes=2", "train.episodes_per_iteration=2",
              "learner.policy_hidden=[16]", "learner.critic_hidden=[16]", "learner.batch_size=8",
              "learner.buffer_capacity=1000", "demos.pool_size=4", "demos.num_offline_demos=2", "early.pool_size=2",
              "learner.offline_updates=20"]
    ways = {"0": ["--compile-ahead", "0"], "1": ["--compile-ahead", "1"], "jobs": ["--jobs", "2"]}
    tables = {k: reproduce.main([*common, *way, "--out", str(tmp_path / k / "r"), "--docs", str(tmp_path / k / "d")])
              for k, way in ways.items()}
    assert tables["0"] == tables["1"] == tables["jobs"]
    for k in ways:
        assert (tmp_path / k / "d" / "reproduction.png").is_file()
    assert (tmp_path / "jobs" / "r" / "logs" / "reach_v0_early.log").is_file()


def test_a_failing_worker_stops_the_run_and_shows_its_log(tmp_path):
    def argv_of(job):
        return ["--tasks", job[0], "--out", str(tmp_path / "r"), "--docs", str(tmp_path / "d")]

    with pytest.raises(SystemExit) as e:
        reproduce.run_in_workers([("reach_v9", "awac")], 2, argv_of, tmp_path / "r", log=lambda m: None)
    assert "the reach_v9 awac sweep failed" in str(e.value) and "unknown ['reach_v9']" in str(e.value)


def test_with_workers_this_process_starts_no_jax_backend_before_them(tmp_path):
    """On a GPU a started backend preallocates 75 % of the card, and the workers would not fit."""
    probe = (
        "import sys; from jax._src import xla_bridge as xb; from clfd_jax import reproduce\n"
        "def workers(*args, **kwargs):\n"
        "    print('backend started before the workers:', xb.backends_are_initialized()); sys.exit(0)\n"
        "reproduce.run_in_workers = workers\n"
        "reproduce.main(['--tasks', 'reach_v0', '--methods', 'awac,early', '--jobs', '2',"
        f" '--out', r'{tmp_path / 'r'}',"
        f" '--docs', r'{tmp_path / 'd'}', '--no-progress'])\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert "backend started before the workers: False" in out.stdout, out.stdout + out.stderr[-2000:]


def test_a_run_flat_at_zero_success_does_not_count_as_converged():
    from clfd_jax.analysis.stats import convergence_step

    assert convergence_step(STEPS, [0.0] * len(STEPS)) is None  # it would "settle" at step 0
    assert convergence_step(STEPS, [p["success_curve"] for p in _points([1.0])][0]) == 20_000


def test_compiling_ahead_compiles_each_sweep_once(tmp_path, monkeypatch):
    """Each sweep's program is compiled once: a second copy, thrown away, would slow the sweep
    running beside it."""
    compiled = []
    monkeypatch.setattr(reproduce, "planned", lambda grid, log: compiled.append(grid.name) or grid.name)
    monkeypatch.setattr(reproduce, "run_one", lambda grid, out, progress, prepared=None: {"prepared": prepared})
    reproduce.main(["--tasks", "reach_v0", "--methods", "awac,early,clfd", "--compile-ahead", "1", "--sweeps-only",
                    "--no-progress", "--out", str(tmp_path / "r"), "--docs", str(tmp_path / "d")])
    assert compiled == ["reach_v0_awac", "reach_v0_early", "reach_v0_clfd"]


def test_grids_name_their_protocol_and_budget_axis():
    g = reproduce.task_grid("push_v0", "clfd", [0, 1], tasks.TASKS["push_v0"].budget, ["train.rollout_chunk=10"],
                            protocol="shared", budget_axis="training")
    assert g.config is None and g.overrides == (
        "env.task=push_v0", "method.name=clfd", "run.total_env_steps=1000000", "method.protocol=shared",
        "curriculum.count_eval_steps=false", "train.rollout_chunk=10")
    # a baseline simulates no curriculum evaluations: both axes are one, and a sweep refuses keys a method ignores
    assert "curriculum.count_eval_steps=false" not in reproduce.task_grid("push_v0", "awac", [0], 10, [], "paper",
                                                                          "training").overrides
    assert min(tasks.TASKS[t].budget for t in ("reach_v0", "reach_v1")) >= 100_000
    assert min(tasks.TASKS[t].budget for t in ("push_v0", "push_v1")) >= 1_000_000
    cfg = g.static_config()
    assert (cfg.method.protocol, cfg.curriculum.count_eval_steps, cfg.run.total_env_steps) == ("shared",
                                                                                               False, 1_000_000)


def test_a_finished_sweep_of_another_protocol_is_refused_not_mixed(tmp_path):
    out = tmp_path / "r"
    _finished_sweep(out, "reach_v0_awac", [1.0])
    grid = reproduce.task_grid("reach_v0", "awac", [0], 60_000, [], protocol="shared")
    static = {"method": {"name": "awac", "protocol": "shared"}}
    (out / "reach_v0_awac" / "sweep.yaml").write_text(json.dumps({"grid": grid.to_dict(), "static_config": static}))
    with pytest.raises(SystemExit, match="ran under protocol 'shared', not 'paper'"):
        reproduce.main(["--report-only", "--tasks", "reach_v0", "--methods", "awac", "--seeds", "1", "--no-progress",
                        "--out", str(out), "--docs", str(tmp_path / "d")])
    table = reproduce.main(["--report-only", "--protocol", "shared", "--tasks", "reach_v0", "--methods", "awac",
                            "--seeds", "1", "--no-progress", "--out", str(out), "--docs", str(tmp_path / "d")])
    assert "| ReachWithObstacleV0 | awac | shared | 1 |" in table


def test_clfd_finished_under_the_other_protocol_is_tabled_not_run_again(tmp_path):
    """clfd's runs are the same under both protocols; a baseline's are not."""
    paper, shared = tmp_path / "paper", tmp_path / "shared"
    for method in ("clfd", "awac"):
        _finished_sweep(paper, f"reach_v0_{method}", [1.0])
        grid = reproduce.task_grid("reach_v0", method, [0], 60_000, [], protocol="paper")
        static = {"method": {"name": method, "protocol": "paper"}}
        (paper / f"reach_v0_{method}" / "sweep.yaml").write_text(json.dumps({"grid": grid.to_dict(),
                                                                             "static_config": static}))
    table = reproduce.main(["--report-only", "--protocol", "shared", "--tasks", "reach_v0", "--methods", "clfd,awac",
                            "--seeds", "1", "--budget", "reach_v0=60000", "--no-progress", "--out", str(shared),
                            "--docs", str(tmp_path / "d")])
    assert "| ReachWithObstacleV0 | clfd | paper = shared | 1 |" in table
    assert "| ReachWithObstacleV0 | awac | shared | not run yet |" in table
    other_budget = reproduce.task_grid("reach_v0", "clfd", [0], 20_000, [], protocol="shared")
    assert other_protocol.sweep_root(shared, other_budget, "clfd", "shared") == shared  # not the same runs: run anew
    assert other_protocol.sweep_root(shared,
                                     reproduce.task_grid("reach_v0", "clfd", [0], 60_000, [], protocol="shared"),
                                     "clfd", "shared") == paper


def test_a_sweep_that_counted_no_evaluation_steps_gets_no_second_axis():
    grid = reproduce.task_grid("reach_v0", "clfd", [0], 60_000, [], budget_axis="training")
    (point,) = _points([1.0])
    point["curriculum_eval_steps_curve"] = [min(2 * t // 5, 8_000) for t in STEPS]  # simulated, not counted
    assert reproduce.training_axis(reproduce.seed_record([point], grid, {})) is None
