"""The benchmark suite: ``python -m bench --list`` names every benchmark, and each one runs with
``--quick`` on the CPU and writes a record of the shared schema (``bench/common.py``). The quick
runs that compile whole roll-outs, iterations or runs take 30 s to a few minutes each on 2 CPU
cores, so they run with ``-m slow``; ``checkpoint`` (seconds) stays in the default suite."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import pytest

from bench import __main__ as harness
from bench import common, train_run

ROOT = pathlib.Path(__file__).resolve().parents[1]
FAST = {"checkpoint"}


def test_list_names_every_benchmark_with_what_it_measures():
    out = subprocess.run([sys.executable, "-m", "bench", "--list"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    rows = [line.split(None, 1) for line in out.splitlines()]
    assert [name for name, _ in rows] == harness.names()
    assert {"env_step", "awac_update", "clfd_iteration", "train_run", "sweep_vs_sequential", "sweep_scaling",
            "rollout", "checkpoint"} <= set(harness.names())
    assert all(what.strip() for _, what in rows)


@pytest.mark.parametrize("name", [n if n in FAST else pytest.param(n, marks=pytest.mark.slow) for n in harness.names()])
def test_each_benchmark_runs_quick_and_writes_its_record(name, tmp_path):
    out = tmp_path / f"{name}.json"
    returned = harness.main([name, "--quick", "--out", str(out)])
    record = json.loads(out.read_text())
    assert record["schema"] == common.SCHEMA and record["name"] == name
    assert record["command"] == f"python -m bench {name} --quick --out {out}"
    assert set(record) == {"schema", "name", "command", "machine", "config", "results", "timestamp", "git_commit"}
    assert record["machine"]["jax_backend"] == "cpu" and record["results"]
    assert record == json.loads(json.dumps(returned))


def test_train_run_reads_the_compile_log():
    stderr = "\n".join([
        "WARNING:jax._src.dispatch:Finished tracing + transforming _iteration for pjit in 8.25 sec",
        "WARNING:jax._src.interpreters.pxla:Finished jaxpr to MLIR module conversion jit(_iteration) in 2.5 sec",
        "WARNING:jax._src.interpreters.pxla:Finished XLA compilation of jit(_iteration) in 47.125 sec",
        "WARNING:jax._src.interpreters.pxla:Finished XLA compilation of jit(_evaluate) in 10.25 sec",
        "WARNING:jax._src.interpreters.pxla:Finished XLA compilation of jit(split) in 0.01 sec",
    ])
    log = train_run.compile_log(stderr)
    assert log["xla_compile"] == {"total_s": 57.4, "count": 3,
                                  "over_1s": {"jit(_iteration)": 47.1, "jit(_evaluate)": 10.2}}
    assert log["lowering"]["total_s"] == 2.5 and log["tracing"]["over_1s"] == {"_iteration": 8.2}
