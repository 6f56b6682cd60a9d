"""What every benchmark shares: the argument parser, one timing helper, the machine it ran on,
and the JSON record it writes.

A record (``SCHEMA``) is one JSON object::

    {"schema": "clfd-jax-bench/1", "name": <benchmark>, "command": "python -m bench <name> ...",
     "machine": {host, platform, cpu, JAX backend and devices, XLA flags, versions, load},
     "config": {what was run: sizes, task, config file, overrides},
     "results": {the numbers}, "timestamp": <UTC, ISO 8601>, "git_commit": <HEAD, "+dirty" if changed>}

It is written to ``--out`` (default ``runs/bench/<name>_<backend>_<host>.json``) after every
part of a benchmark, so a run stopped early keeps what it measured.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata as md
import json
import os
import pathlib
import platform
import socket
import subprocess
import time
from typing import Any, Callable

SCHEMA = "clfd-jax-bench/1"
ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "flax", "optax", "orbax-checkpoint", "numpy")
# A learner small enough that a --quick run compiles and runs in seconds to minutes on a CPU
TINY_LEARNER = ("learner.policy_hidden=[16]", "learner.critic_hidden=[16]", "learner.batch_size=16",
                "learner.buffer_capacity=2000")


def name_of(module: str) -> str:
    """A benchmark's name: its module's, without the package (``bench.env_step`` -> ``env_step``)."""
    return module.rsplit(".", 1)[-1]


def parser(module: str, doc: str) -> argparse.ArgumentParser:
    """An argument parser with the flags every benchmark takes (``--quick``, ``--out``); its
    description is ``doc`` (the module docstring) up to its first blank line."""
    p = argparse.ArgumentParser(prog=f"python -m bench {name_of(module)}", description=doc.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="tiny sizes: a smoke run (seconds to a few minutes on a CPU)")
    p.add_argument("--out", type=pathlib.Path, default=None,
                   help="JSON record path (default runs/bench/<name>_<backend>_<host>.json)")
    return p


def add_setting(p: argparse.ArgumentParser, method: str) -> None:
    """``--task`` / ``--method``, the paper's setting as ``train.py`` takes them, and ``--config``, a
    run config file under them (``setting``)."""
    p.add_argument("--task", default="reach_v0", help="short task name (default: reach_v0)")
    p.add_argument("--method", default=method, help=f"method (default: {method})")
    p.add_argument("--config", default=None, help="a run config file (default: configs/defaults.yaml)")


def setting(a: argparse.Namespace) -> list[str]:
    """The overrides of ``add_setting``'s task and method, then the benchmark's own."""
    from clfd_jax.config import paper_setting

    return [*paper_setting(a.task, a.method), *a.overrides]


def timed(fn: Callable, *args, repeats: int = 3, chain: bool = False) -> tuple[dict, Any]:
    """Times ``fn(*args)``: one first call (compilation included), then ``repeats`` more, each
    blocked until its result is ready (``jax.block_until_ready``).

    Returns ({"first_s", "best_s", "compile_s", "calls_s"}, the last call's output). ``best_s``
    is the fastest later call (the first when ``repeats`` is 0); ``compile_s`` is first minus
    best (None when ``repeats`` is 0). With ``chain`` each call's output is the next call's
    only argument (for a function that donates its input, e.g. a learner state)."""
    import jax

    calls = []
    for _ in range(1 + repeats):
        t = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        calls.append(time.perf_counter() - t)
        if chain:
            args = (out,)
    best = min(calls[1:]) if repeats else calls[0]
    return {"first_s": calls[0], "best_s": best, "compile_s": calls[0] - best if repeats else None,
            "calls_s": calls}, out


def _version(pkg: str) -> str | None:
    try:
        return md.version(pkg)
    except md.PackageNotFoundError:
        return None


def _cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def machine_info() -> dict:
    """Host, CPU, JAX backend and devices, XLA flags, matmul precision, package versions, load."""
    import jax

    devs = jax.devices()
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "host": socket.gethostname(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_model": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpu_usable": usable,
        "jax_backend": jax.default_backend(),
        "jax_devices": [str(d) for d in devs],
        "device_kind": devs[0].device_kind,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "matmul_precision": jax.config.jax_default_matmul_precision,  # None: the backend default (TF32 on GPU)
        "loadavg": os.getloadavg(),  # a busy shared host shows here
        "versions": {p: _version(p) for p in PACKAGES},
    }


def git_commit() -> str | None:
    """HEAD of the checkout the benchmark ran from, with "+dirty" if tracked files differ from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


class Record:
    """A benchmark's JSON record; ``save(results)`` rewrites the file with the results so far."""

    def __init__(self, module: str, argv: list[str], config: dict, out: pathlib.Path | None):
        import jax

        name = name_of(module)
        self.data = {
            "schema": SCHEMA, "name": name, "command": " ".join(["python -m bench", name, *argv]),
            "machine": machine_info(), "config": config, "results": None,
            "timestamp": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "git_commit": git_commit(),
        }
        self.path = out or ROOT / "runs" / "bench" / f"{name}_{jax.default_backend()}_{socket.gethostname()}.json"
        print(json.dumps(self.data["machine"]), flush=True)

    def save(self, results: Any) -> dict:
        self.data["results"] = results
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.data, indent=1))
        tmp.replace(self.path)
        return self.data
