"""Live queries: a person answers clfd's / EARLY's queries while training pauses.

With ``curriculum.demonstrator=human`` the jitted iteration only decides its queries (metrics
``human_query``, ``human_query_start``); between iterations the runner calls
``LiveQueries.answer``, which presents each to the teacher and applies the demos with the method's
own jitted ``answer_queries`` (the code the in-graph demonstrators go through), and checkpoints at
once, so an interrupted session keeps every finished demo. A teacher is anything with
``demonstrate(start, label) -> teleop.DemoResult``: ``Teleop`` (a person at the page) or
``ReplayTeacher`` (recorded demos in order). Its records and their resume: docs/HUMAN_STUDY.md.
"""

from __future__ import annotations

import json
import pathlib
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from clfd_jax.human.teleop import DemoResult, Teleop
from clfd_jax.methods.base import answered_on_host
from envs import demo_pool
from envs.trajectory import Trajectory

LOG_NAME = "human_queries.jsonl"
DEMO_DIR = "human_demos"


class ReplayTeacher:
    """Answers the k-th query with the k-th of ``demos`` (a numpy/JAX ``Trajectory`` [N, T]),
    from the demo's own start (the paper feeds phase 1/3/4 demos "sequentially during queries");
    once they are used up, queries are given up (not answered)."""

    def __init__(self, demos: Trajectory):
        self.demos = jax.tree.map(np.asarray, demos)
        self.used = 0

    def skip(self, n: int) -> None:
        """A resumed run has already used ``n`` demos."""
        self.used = n

    def demonstrate(self, start, label: str = "") -> DemoResult:
        n = self.demos.length.shape[0]
        if self.used >= n:
            return DemoResult(np.asarray(start, np.float32), None, 0.0, [])
        demo = jax.tree.map(lambda x: x[self.used], self.demos)
        self.used += 1
        return DemoResult(demo.states[0].astype(np.float32), demo, 0.0, [])

    def close(self) -> None:
        pass


def web_teacher(cfg, env, log: Callable[[str], None] = print) -> Teleop:
    """The web interface with the run's ``[human]`` settings, started (prints its URL)."""
    H = cfg.human
    t = Teleop(env, host=H.host, port=H.port, token=H.token, rate=H.rate, max_attempts=H.max_attempts, log=log)
    t.start()
    return t


def _blank(env) -> Trajectory:
    T, o, d = env.spec.horizon, env.observation_size, env.start_size
    z = lambda *s: np.zeros(s, np.float32)  # noqa: E731
    return Trajectory(obs=z(T, o), action=z(T, 3), reward=z(T), next_obs=z(T, o), done=z(T),
                      valid=np.zeros(T, bool), states=z(T + 1, d), length=np.int32(0), success=np.bool_(False))


class LiveQueries:
    """The host side of ``demonstrator=human`` for one run (see the module docstring)."""

    def __init__(self, cfg, trainer, out_dir: pathlib.Path, teacher=None, stop_after_budget: bool = False,
                 log: Callable[[str], None] = print):
        if not answered_on_host(trainer.method):
            raise ValueError(f"demonstrator=human needs an active method (clfd or early), not {cfg.method.name!r}")
        self.cfg, self.trainer, self.env, self.method = cfg, trainer, trainer.env, trainer.method
        self.out_dir = pathlib.Path(out_dir)
        self.teacher, self._own_teacher = teacher, teacher is None
        self.stop_after_budget, self.log = stop_after_budget, log
        self.budget = cfg.curriculum.demo_budget
        self.stop = False
        self.log_path = self.out_dir / LOG_NAME
        (self.out_dir / DEMO_DIR).mkdir(parents=True, exist_ok=True)
        method = self.method
        self._apply = jax.jit(
            lambda st, starts, demos, want, hp, m: method.answer_queries(trainer.steps, st, starts, demos, want, hp, m))

    # ------------------------------------------------------------------ resume
    def rows(self) -> list[dict[str, Any]]:
        if not self.log_path.exists():
            return []
        return [json.loads(line) for line in self.log_path.read_text().splitlines() if line.strip()]

    def resume(self, state) -> None:
        """Keeps only what the restored checkpoint contains (rows up to its env step)."""
        steps = int(state.env_steps)
        keep = [r for r in self.rows() if r["env_steps_after"] <= steps]
        for r in self.rows():
            if r["env_steps_after"] > steps and r.get("demo_file"):
                (self.out_dir / r["demo_file"]).unlink(missing_ok=True)
        self.log_path.write_text("".join(json.dumps(r) + "\n" for r in keep))
        if isinstance(self.teacher, ReplayTeacher):
            self.teacher.skip(sum(r["success"] for r in keep))
        self.stop = self.stop_after_budget and int(state.strategy.n_queried) >= self.budget

    # ------------------------------------------------------------------ answering
    def _teacher(self):
        if self.teacher is None:  # started at the first query: a resumed run past its budget needs none
            self.teacher = web_teacher(self.cfg, self.env, self.log)
        return self.teacher

    def _ask(self, start: np.ndarray, number: int, state, iteration_env_steps: int) -> DemoResult:
        label = f"query {number} of {self.budget}"
        self.log(f"[teacher] {label}: start {np.round(start, 3).tolist()} (training paused)")
        return self._teacher().demonstrate(start, label=label)

    def _record(self, res: DemoResult, number: int, env_steps_before: int, env_steps_after: int,
                n_queried: int) -> dict[str, Any]:
        row = {"query": number, "env_steps": env_steps_before, "env_steps_after": env_steps_after,
               "n_queried": n_queried, **res.log_row()}
        if res.demo is not None:
            name = f"{DEMO_DIR}/q{number:03d}.npz"
            demo_pool.save(self.out_dir / name, jax.tree.map(lambda x: np.asarray(x)[None], res.demo),
                           self.env.spec.name)
            row["demo_file"] = name
        return row

    def answer(self, state, m: dict[str, Any]) -> tuple[Any, dict[str, Any], int]:
        """Answers the queries the last iteration decided; returns (state, metrics, how many
        queries were presented). Call right after ``Trainer.iteration``; checkpoint if > 0."""
        want = np.atleast_1d(np.asarray(m.pop("human_query")))
        starts = np.asarray(m.pop("human_query_start")).reshape(want.shape[0], -1)
        if not want.any():
            return state, m, 0
        rows, human_s, failed = [], 0.0, 0
        n0 = int(state.strategy.n_queried)
        results, q_starts = [], starts.copy()
        for i in np.flatnonzero(want):  # asked in order; a demo given up on is not counted
            res = self._ask(starts[i], n0 + sum(r.success for r in results) + 1, state, int(state.env_steps))
            results.append(res)
            q_starts[i] = res.start
        it = iter(results)
        demos = [next(it).demo if w else None for w in want]
        demos = [d if d is not None else _blank(self.env) for d in demos]  # (a blank demo has success false)
        stacked = jax.tree.map(lambda *xs: jnp.asarray(np.stack(xs)), *demos)
        before = int(state.env_steps)
        state, m2 = self._apply(state, jnp.asarray(q_starts), stacked, jnp.asarray(want), self.trainer.hp,
                                {k: jnp.asarray(v) for k, v in m.items() if not isinstance(v, (list, str))})
        m.update(jax.device_get(m2))
        n = n0
        for res in results:
            n += res.success
            rows.append(self._record(res, n0 + len(rows) + 1, before, int(state.env_steps), n))
        m["env_steps"] = state.env_steps
        for res in results:
            human_s += res.human_s
            failed += res.failed_attempts
        m.update(human_s=human_s, human_failed=failed, human_queries=len(results))
        with open(self.log_path, "a") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")
        for r in rows:
            self.log(f"[teacher] query {r['query']}: {'done' if r['success'] else 'given up'} in {r['human_s']:.1f} s, "
                     f"{r['failed_attempts']} failed attempts")
        if self.stop_after_budget and int(state.strategy.n_queried) >= self.budget:
            self.stop = True
        return state, m, len(results)

    def close(self) -> None:
        if self._own_teacher and self.teacher is not None:
            self.teacher.close()


def demos_of(run_dir: str | pathlib.Path, env) -> Trajectory | None:
    """Every demo a person gave in a run, in query order, as one pool (None if there is none)."""
    run_dir = pathlib.Path(run_dir)
    files = sorted((run_dir / DEMO_DIR).glob("q*.npz"))
    if not files:
        return None
    parts = [demo_pool.load(f, env) for f in files]
    return jax.tree.map(lambda *xs: jnp.concatenate(xs), *parts)
