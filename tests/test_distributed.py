"""A sweep over several processes (two local processes of one CPU device each, gloo on 127.0.0.1)
gives bitwise the records of the same grid in one process on two devices, resumes after a kill, and
refuses each mismatch with its message. The grid trains on the point hand, three runs, so that the
second device holds a padding copy."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest
import yaml

import train
from clfd_jax.analysis.sweep_report import read_points
from clfd_jax.core.grid import GridError, load_grid
from clfd_jax.running import sweep
from conftest import POINT, tiny_overrides

RUN = ["run.total_env_steps=500", "run.eval_every=250", "run.eval_episodes=4"]
GRID = {"learner.lam": [0.3, 1.0, 3.0]}  # 3 runs on 2 devices: the second one's second row is a copy
# Process 1 kills itself (SIGKILL) as its second segment starts: after the first checkpoint, which
# both processes committed, and while process 0 runs on to the barrier after that segment.
KILL_PROCESS_1_AT_SEGMENT_2 = """
import os, signal, sys
from clfd_jax.running import sweep
calls = {"n": 0}
real = sweep.Sweep.run_segment
def run_segment(self, *args):
    calls["n"] += 1
    if calls["n"] == 2 and self.process == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return real(self, *args)
sweep.Sweep.run_segment = run_segment
import train
sys.exit(train.main(sys.argv[1:]))
"""


def write_grid(path, *extra):
    doc = {"name": "duo", "overrides": ["method.name=awac", *tiny_overrides("awac", *RUN, POINT, *extra)], "grid": GRID}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def one_device_env() -> dict:
    """The suite's environment with one CPU device per process (conftest forces four)."""
    env = dict(os.environ)
    env["XLA_FLAGS"] = re.sub(r"--xla_force_host_platform_device_count=\d+", "", env.get("XLA_FLAGS", "")).strip() \
        + " --xla_force_host_platform_device_count=1"
    return env


def launch(port: int, args_of, script: str | None = None, n: int = 2) -> list[subprocess.Popen]:
    """``n`` processes of ``train.py sweep``, process ``i`` with ``args_of(i)`` and the cluster flags."""
    head = [sys.executable, "-c", script] if script else [sys.executable, "train.py"]
    return [subprocess.Popen([*head, "sweep", *args_of(i), "--no-progress", "--coordinator", f"127.0.0.1:{port}",
                              "--num-processes", str(n), "--process-id", str(i)],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=one_device_env())
            for i in range(n)]


def finish(procs, timeout=600) -> list[tuple[int, str]]:
    out = []
    for p in procs:
        try:
            text = p.communicate(timeout=timeout)[0]
        except subprocess.TimeoutExpired:
            for q in procs:
                q.kill()
            raise
        out.append((p.returncode, text))
    return out


def sweep_args(grid, out):
    return ["--grid", str(grid), "--segment-points", "1", "--out-dir", str(out)]


@pytest.fixture(scope="module")
def grid_file(tmp_path_factory):
    return write_grid(tmp_path_factory.mktemp("grid") / "duo.yaml")


@pytest.fixture(scope="module")
def one_process(grid_file, tmp_path_factory):
    """The grid in this process on two devices."""
    out = tmp_path_factory.mktemp("one")
    summary = sweep.run_sweep(load_grid(grid_file), out, n_devices=2, segment_points=1, progress=False)
    assert (summary["plan"]["processes"], summary["plan"]["devices"], summary["plan"]["batch"]) == (1, 2, 4)
    return out / "duo"


@pytest.fixture(scope="module")
def two_processes(grid_file, tmp_path_factory):
    """The grid in two processes of one device each."""
    out = tmp_path_factory.mktemp("two")
    results = finish(launch(free_port(), lambda i: sweep_args(grid_file, out)))
    for rc, text in results:
        assert rc == 0, text[-3000:]
    return out / "duo", results


def test_two_processes_give_the_records_of_one(one_process, two_processes):
    out, ((_, log0), (_, log1)) = two_processes
    assert read_points(out) == read_points(one_process)  # bitwise: each device runs the same program
    assert "3 runs on 2 processes x 1 x cpu" in log0 and "1 padding copies of the last run" in log0
    # process 0 reports the whole sweep, the other its own runs (the rows it holds: run 2 and the copy)
    assert re.search(r"process 0/2: segment 3/3 batch=1/1", log0)
    assert re.search(r"process 1/2: segment 3/3 its runs 2-3 of the batch: ", log1)
    assert "compiling" not in log1 and log1.count("summary: ") == 1


# Slow (two minutes on 2 cores: four processes compile); the default suite keeps the two-process
# records and the one-process kill/resume tests (tests/test_kill_resume.py).
@pytest.mark.slow
def test_a_killed_process_stops_the_other_and_both_resume_to_the_uninterrupted_records(grid_file, two_processes,
                                                                                       tmp_path, capsys):
    whole, _ = two_processes
    port = free_port()
    procs = launch(port, lambda i: [*sweep_args(grid_file, tmp_path), "--barrier-timeout", "20",
                                    "--heartbeat-timeout", "120"], script=KILL_PROCESS_1_AT_SEGMENT_2)
    (rc0, log0), (rc1, log1) = finish(procs)
    assert rc1 == -9, log1[-3000:]
    assert rc0 == 3, log0[-3000:]  # it stopped by itself at the barrier, not by JAX's heartbeat timeout (an abort)
    assert "process 0 of 2: process 1 did not reach segment 2 of batch 1 within 20 s" in log0, log0[-3000:]
    out = tmp_path / "duo"
    assert not (out / "summary.json").exists() and sorted(p.name for p in (out / "checkpoints").iterdir()) == ["1"]

    # in one process: refused, with what it was started with
    assert train.main(["--resume", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert (f"{out} was started as 2 processes x 1 device each; this resume runs 1 process x 1 device each: resume it "
            "with 2 process(es) (--num-processes) of 1 device(s) each (--devices 1)") in err

    results = finish(launch(free_port(), lambda i: ["--resume", str(out)]))
    for rc, text in results:
        assert rc == 0, text[-3000:]
    assert read_points(out) == read_points(whole)


def test_processes_started_with_different_sweeps_are_refused(tmp_path):
    """Each process's resolved grid, config and settings against process 0's, before anything runs."""
    other = write_grid(tmp_path / "other.yaml", "learner.discount=0.9")
    same = write_grid(tmp_path / "duo.yaml")
    results = finish(launch(free_port(), lambda i: sweep_args(other if i == 1 else same, tmp_path)), timeout=300)
    for rc, text in results:
        assert rc == 2, text[-3000:]
        assert re.search(r"error: process \d/2: process 1 was started with another sweep than process 0 \(hash "
                         r"[0-9a-f]{12} against [0-9a-f]{12}: overrides it adds: learner\.discount=0\.9; "
                         r"learner\.discount: 0\.99 -> 0\.9\); start every process with the same grid",
                         text), text[-3000:]
    assert not (tmp_path / "duo").exists()  # nothing written


def test_train_py_sweep_says_when_the_coordinator_cannot_be_reached():
    port = free_port()  # nothing listens there
    t = time.monotonic()
    proc = subprocess.run([sys.executable, "train.py", "sweep", "--grid", "unused.yaml", "--coordinator",
                           f"127.0.0.1:{port}", "--num-processes", "2", "--process-id", "1", "--connect-timeout", "2"],
                          capture_output=True, text=True, env=one_device_env(), timeout=120)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert time.monotonic() - t < 60
    assert (f"error: process 1 of 2: cannot reach the coordinator at 127.0.0.1:{port} within 2 s (Connection refused); "
            "process 0 serves it") in proc.stderr


@pytest.mark.parametrize("cluster, message", [
    (dict(coordinator="127.0.0.1:{port}", num_processes=2, process_id=1, connect_timeout=1),
     "process 1 of 2: cannot reach the coordinator at 127.0.0.1:{port} within 1 s (Connection refused)"),
    (dict(coordinator="127.0.0.1:1", num_processes=2, process_id=2),
     "--process-id 2 with --num-processes 2: the ids are 0 .. 1"),
    (dict(num_processes=2), "a multi-process sweep needs --coordinator, --process-id: no cluster environment"),
    (dict(coordinator="nohost", num_processes=2, process_id=0), "expected HOST:PORT"),
], ids=["unreachable", "id", "missing", "address"])
def test_a_process_that_cannot_join_says_why(cluster, message, monkeypatch):
    """Checked before JAX is asked to connect (the unreachable coordinator within its timeout)."""
    from clfd_jax.running import distributed

    for name in [k for k in os.environ if k.startswith(("SLURM_", "OMPI_", "KUBERNETES_"))]:
        monkeypatch.delenv(name)
    port = free_port()
    cluster = {k: v.format(port=port) if isinstance(v, str) else v for k, v in cluster.items()}
    t = time.monotonic()
    with pytest.raises(distributed.DistributedError, match=re.escape(message.format(port=port))):
        distributed.initialize(distributed.Cluster(**cluster))
    assert time.monotonic() - t < 10


def test_a_grid_too_small_for_its_processes_is_refused():
    """Runs go to the processes in blocks; one left with padding copies only is refused with the numbers."""
    fake = SimpleNamespace(n_processes=3, n_local=1, points=[{}, {}], devices=[0, 1, 2])
    fake.my_rows = lambda batch: slice(0, batch // 3)
    with pytest.raises(GridError,
                       match=r"the grid has 2 runs; over 3 processes x 1 devices they go 1 per device, 1 per "
                                        r"process, so process 2 would run only padding copies: run it on at most 2 "
                                        r"processes"):
        sweep.Sweep._check_every_process_has_runs(fake, 3)
    fake.points = [{}] * 3  # one each: runs
    sweep.Sweep._check_every_process_has_runs(fake, 3)


def reproduce_in_two_processes(tmp_path, *args) -> list[tuple[int, str]]:
    """``python -m clfd_jax.reproduce`` in two processes with the cluster flags, each with its own ``--docs``."""
    port = free_port()
    return finish([subprocess.Popen([sys.executable, "-m", "clfd_jax.reproduce", *args, "--no-progress", "--out",
                                     str(tmp_path / "r"), "--docs", str(tmp_path / f"d{i}"), "--coordinator",
                                     f"127.0.0.1:{port}", "--num-processes", "2", "--process-id", str(i)],
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=one_device_env())
                   for i in range(2)])


def test_reproduce_in_several_processes_writes_the_docs_on_process_0_alone(tmp_path):
    """The figure, table and records go to process 0's ``--docs``; the other writes nothing."""
    folder = tmp_path / "r" / "reach_v0_awac"
    folder.mkdir(parents=True)
    steps = [0, 250, 500]
    (folder / "points.jsonl").write_text("".join(json.dumps(
        {"run.seed": i, "final_success": 1.0, "best_success": 1.0, "env_steps": 500, "env_steps_curve": steps,
         "success_curve": [0.0, 1.0, 1.0], "last_iteration": {}, "diverged_at_step": None}) + "\n" for i in range(2)))
    (folder / "summary.json").write_text(json.dumps({"wall_s": 1.0, "plan": {"compile_s": 2.0, "device": "cpu"}}))
    (rc0, log0), (rc1, log1) = reproduce_in_two_processes(tmp_path, "--report-only", "--tasks", "reach_v0", "--methods",
                                                          "awac", "--seeds", "2")
    assert rc0 == 0 and rc1 == 0, log0[-3000:] + log1[-3000:]
    assert "| ReachWithObstacleV0 | awac | paper | 2 |" in log0 and "| awac |" not in log1
    assert sorted(p.name for p in (tmp_path / "d0").iterdir()) == ["reach_v0_awac.json", "reproduction.md",
                                                                  "reproduction.png"]
    assert not (tmp_path / "d1").exists()


@pytest.mark.slow
def test_reproduce_runs_each_sweep_over_several_processes(tmp_path):
    """Every sweep of ``python -m clfd_jax.reproduce`` with the cluster flags spans both processes (as
    ``train.py sweep`` does): 3 min on 2 busy cores, so in ``-m slow``."""
    tiny = tiny_overrides("awac", "run.eval_every=250", "run.eval_episodes=2", POINT)
    (rc0, log0), (rc1, log1) = reproduce_in_two_processes(tmp_path, "--tasks", "reach_v0", "--methods", "awac",
                                                          "--seeds", "2", "--budget", "reach_v0=500", *tiny)
    assert rc0 == 0 and rc1 == 0, log0[-3000:] + log1[-3000:]
    assert "2 runs on 2 processes x 1 x cpu" in log0 and "| ReachWithObstacleV0 | awac | paper | 2 |" in log0
    assert (tmp_path / "d0" / "reach_v0_awac.json").is_file() and not (tmp_path / "d1").exists()
    assert len(read_points(tmp_path / "r" / "reach_v0_awac")) == 2


@pytest.mark.parametrize("flags, message", [
    (["--jobs", "2"], "--jobs 2 runs sweeps in worker processes of this host; in several processes"),
    (["--compile-ahead", "1"], "--compile-ahead 1: in several processes the sweeps compile one after another"),
])
def test_reproduce_refuses_what_several_processes_cannot_do(flags, message, tmp_path):
    """Refused before joining the others (no coordinator is needed to hear why)."""
    from clfd_jax import reproduce

    with pytest.raises(SystemExit, match=re.escape(message)):
        reproduce.main([*flags, "--coordinator", "127.0.0.1:1", "--num-processes", "2", "--process-id", "1",
                        "--out", str(tmp_path / "r"), "--docs", str(tmp_path / "d")])
    assert not (tmp_path / "d").exists()
