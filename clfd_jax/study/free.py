"""Free demonstrations: the person chooses each start (cube and hand) and demonstrates from it.

    python -m clfd_jax.study.free --task push_v0 --n 10 --out demos/p01_free.npz

Every successful demo is appended to ``--out`` at once, in the demo-pool format
(``envs/demo_pool.py``: loadable with ``demo_pool.load``, usable as ``demos.pool_path`` to
train AWAC, or fed to clfd / EARLY in order with ``live.ReplayTeacher`` as in the paper's
phases 1, 3 and 4); one row per demo (chosen start, human time, failed attempts, every
attempt) goes to ``<out>.jsonl``. Run the same command again after an interruption: it keeps
the demos already in ``--out`` and asks only for the rest.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
from typing import Callable

import jax
import numpy as np

from envs import demo_pool
from envs.trajectory import Trajectory


def log_path(out: pathlib.Path) -> pathlib.Path:
    return out.with_suffix(".jsonl")


def collect(teacher, env, n: int, out: str | pathlib.Path, label: str = "free demo",
            log: Callable[[str], None] = print) -> Trajectory:
    """``n`` successful free demos from ``teacher`` (``Teleop``: ``choose_start`` then
    ``demonstrate``); saved after each one; returns them as one pool [n, T] (numpy)."""
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    have: list[Trajectory] = []
    if out.exists():
        pool = demo_pool.load(out, env)
        have = [jax.tree.map(lambda x, i=i: np.asarray(x[i]), pool) for i in range(int(pool.length.shape[0]))]
        log(f"[teacher] {out} already holds {len(have)} demos; {max(n - len(have), 0)} to go")
    while len(have) < n:
        k = len(have) + 1
        start = teacher.choose_start(label=f"{label} {k} of {n}: choose the start")
        t_choose = time.monotonic()
        res = teacher.demonstrate(start, label=f"{label} {k} of {n}", chosen=True)
        row = {"demo": k, "time": time.time(), **res.log_row(),
               "choose_to_end_s": round(time.monotonic() - t_choose, 3)}
        with open(log_path(out), "a") as f:
            f.write(json.dumps(row) + "\n")
        if res.demo is None:
            log(f"[teacher] {label} {k}: given up after {len(res.attempts)} attempts; choose again")
            continue
        have.append(res.demo)
        demo_pool.save(out, jax.tree.map(lambda *xs: np.stack(xs), *have), env.spec.name)
        log(f"[teacher] {label} {k} of {n}: {res.human_s:.1f} s, {res.failed_attempts} failed attempts -> {out}")
    return jax.tree.map(lambda *xs: np.stack(xs), *have[:n])


def main(argv=None) -> int:
    import envs
    from clfd_jax.human.teleop import Teleop, TeleopError
    from clfd_jax.running import compile_cache

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", required=True, help=f"{', '.join(envs.tasks.TASKS)} or an env name")
    p.add_argument("--n", type=int, default=10, help="successful demos to collect")
    p.add_argument("--out", required=True, help="demo-pool .npz to write (appended to if it exists)")
    p.add_argument("--host", default="127.0.0.1", help="interface address (not localhost: a token is required)")
    p.add_argument("--port", type=int, default=8765)
    p.add_argument("--token", default=None, help="per-session token (default: none on localhost, generated otherwise)")
    p.add_argument("--rate", type=float, default=25.0, help="control steps per second (25: real time)")
    p.add_argument("--max-attempts", type=int, default=20)
    a = p.parse_args(argv)
    compile_cache.enable()
    try:
        env = envs.make(a.task)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        with Teleop(env, a.host, a.port, a.token, a.rate, a.max_attempts) as t:
            collect(t, env, a.n, a.out)
            t.message(f"Done: {a.n} demos saved. You can close this page.")
    except (TeleopError, demo_pool.DemoPoolError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"interrupted; the finished demos are in {a.out} (run the command again to go on)", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
