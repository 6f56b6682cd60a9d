"""The study protocol's session folder, with a scripted teacher (the oracle's demos from the
starts it chooses) standing in for the web page (tested in test_human_teleop.py). The default
tests run a pilot session on the Reach tasks (cheap oracle demos, programs shared with
test_oracle.py); a whole pilot session with phase-2 training, the per-phase policies and the analysis is
``-m slow``."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

from clfd_jax.human.teleop import Attempt, DemoResult
from clfd_jax.study import analysis
from clfd_jax.study import session as study
from envs import demo_pool

PILOT = study.PILOT_TASKS
N_TABLE = 64  # the batch of test_oracle.py's default success checks (N_STARTS_QUICK): the same compiled programs


@pytest.fixture(scope="module")
def tables(fns):
    """Per task: oracle demos from 200 valid random starts (one batched call each, on first use)."""
    from envs import sampling

    class Tables(dict):
        def __missing__(self, name):
            f = fns(name)
            starts, _ = sampling.valid_uniform_starts(f.env, jax.random.PRNGKey(3), N_TABLE)
            demos = f.demos(starts, jax.random.split(jax.random.PRNGKey(4), N_TABLE), 0.0, 0.5)
            self[name] = jax.tree.map(np.asarray, (starts, demos))
            return self[name]

    return Tables()


class ScriptedTeacher:
    """Duck-types ``Teleop``: chooses starts from the table, demonstrates with the oracle (a
    failed attempt first on every other demo), answers forms with fixed values."""

    def __init__(self, env, fns, tables, log: list):
        self.env, self.f, self.log, self.max_attempts, self.n = env, fns(env.spec.name), log, 20, 0
        self.starts, self.demos = tables[env.spec.name]
        self.next, self.closed = 0, False

    def message(self, text):
        self.log.append(("message", self.env.spec.name, text))

    def choose_start(self, label="", default=None):
        self.log.append(("choose", self.env.spec.name, label))
        while not self.demos.success[self.next]:
            self.next += 1
        self.next += 1
        return self.starts[self.next - 1]

    def demonstrate(self, start, label="", chosen=False):
        self.n += 1
        hit = np.flatnonzero(np.all(np.isclose(self.starts, start, atol=1e-6), axis=1))
        if len(hit):
            demo = jax.tree.map(lambda x: x[hit[0]], self.demos)
        else:  # a queried start (phase 2, slow test only): one more oracle call
            key = jax.random.split(jax.random.PRNGKey(self.n), 1)
            demo = jax.tree.map(lambda x: np.asarray(x[0]), self.f.demos(np.asarray(start)[None], key, 0.0, 1.0))
        if not bool(demo.success):  # a start the oracle cannot do: given up
            return DemoResult(np.asarray(start), None, 4.0, [Attempt("timeout", 120, 4.0)])
        attempts = [Attempt("touch", 7, 0.3)] * (self.n % 2) + [Attempt("success", int(demo.length), 1.0)]
        return DemoResult(np.asarray(start), demo, 1.5, attempts)

    def ask(self, form):
        self.log.append(("ask", self.env.spec.name, form["id"]))
        return {q["id"]: (5 if q["kind"] == "scale" else "from easy to hard") for q in form["questions"]}

    def close(self):
        self.closed = True


def test_free_phases_fill_the_session_folder_and_are_not_redone(fns, tables, tmp_path):
    session = study.Session(tmp_path / "P01")
    session.create("P01", "clfd", 3, ["learner.batch_size=16"], tasks=PILOT)
    log: list = []
    made = []

    def teacher_for(env):
        made.append(ScriptedTeacher(env, fns, tables, log))
        return made[-1]

    study.run_session(session, teacher_for, log=lambda s: None, phases=(1, 3, 4))
    for k, task in ((1, "ReachWithObstacleV0"), (3, "ReachWithObstacleV0"), (4, "ReachWithObstacleV1")):
        import envs

        pool = demo_pool.load(tmp_path / "P01" / f"phase{k}" / "demos.npz", envs.make(task))
        assert pool.length.shape == (3,) and bool(np.all(pool.success))
        rows = [json.loads(x) for x in (tmp_path / "P01" / f"phase{k}" / "demos.jsonl").read_text().splitlines()]
        assert [r["demo"] for r in rows] == [1, 2, 3] and all("human_s" in r and "failed_attempts" in r for r in rows)
    answers = json.loads((tmp_path / "P01" / "phase1" / "questionnaire.json").read_text())
    assert answers == {"strategy": "from easy to hard"}
    assert not (tmp_path / "P01" / "phase4" / "questionnaire.json").exists()  # none after the transfer test
    assert [m.env.spec.name for m in made] == ["ReachWithObstacleV0", "ReachWithObstacleV1"]
    assert all(m.closed for m in made)
    assert session.meta()["done"] == ["phase1", "phase3", "phase4"]
    n_log = len(log)
    study.run_session(session, teacher_for, log=lambda s: None, phases=(1, 3, 4))  # finished phases: nothing asked
    assert [e[0] for e in log[n_log:]] == ["message"]
    with pytest.raises(ValueError, match="holds participant 'P01'"):
        session.create("P02", "early", 3, [])
    with pytest.raises(ValueError, match="phase 2 is not finished"):
        study.train_policies(session, 100, phases=(2,))


def test_nasa_tlx_form_has_the_six_raw_scales():
    f = study.form(2)
    scales = [q for q in f["questions"] if q["kind"] == "scale"]
    assert [q["id"] for q in scales] == [f"tlx_{k}" for k in ("mental", "physical", "temporal", "performance",
                                                               "effort", "frustration")]
    assert all(q["range"] == [0, 20] for q in scales)


# The session's overrides serve all its phases' methods (the group's and AWAC), each reading its own.
STUDY = ["demos.num_offline_demos=2", "learner.buffer_capacity=20000", "curriculum.query_every=1",
         "run.eval_episodes=2",
         "run.eval_every=100000", "early.pool_size=2", "early.rho=1.0", "run.total_env_steps=20000"]


@pytest.mark.slow
@pytest.mark.parametrize("group", ["clfd", "early"])
def test_whole_session_trains_the_phase_policies_and_analyses(fns, tables, tmp_path, group, tiny):
    session = study.Session(tmp_path / "P")
    # Reach pilot tasks: on the Push tasks clfd's first query (g~ = 1, the hand still touching the
    # cube at s_base[T_b - 1]) has no valid start, so clfd never queries there (methods/clfd.py).
    session.create("P", group, 2, tiny(group, *STUDY), tasks=PILOT)
    log: list = []
    study.run_session(session, lambda env: ScriptedTeacher(env, fns, tables, log), log=lambda s: None,
                      phases=(1, 2, 3, 4))
    rows = [json.loads(x) for x in (tmp_path / "P" / "phase2" / "run" / "human_queries.jsonl").read_text().splitlines()]
    assert sum(r["success"] for r in rows) == 2
    assert ("ask", "ReachWithObstacleV0", "phase2") in log
    results = study.train_policies(session, 1500, log=lambda s: None)
    assert set(results) == {"phase1", "phase2", "phase3", "phase4"}
    assert results["phase2"]["env_steps"] >= 1500
    m = analysis.participant(tmp_path / "P")
    assert m["failed_attempts"] == sum(r["failed_attempts"] for r in rows)
    assert m["human_time_min"] == pytest.approx(3 / 60)
