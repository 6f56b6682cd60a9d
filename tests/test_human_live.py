"""``demonstrator=human`` through the real runner (slow: it compiles a training iteration): the
iteration only decides its queries, the host answers them, a Ctrl-C while the person
demonstrates checkpoints, and the resumed run keeps every finished demo and asks again."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

from clfd_jax.config import load_config, paper_setting
from clfd_jax.human.live import ReplayTeacher, demos_of
from clfd_jax.running import metrics_log, runner

# Queries from the first iteration on, a budget of 3, no evaluation but at the start.
HUMAN = ["curriculum.demo_budget=3", "run.total_env_steps=100000", "run.eval_every=100000", "run.eval_episodes=2",
         "demonstrator=human"]
METHOD = {"clfd": ["curriculum.query_every=1"], "early": ["early.pool_size=2", "early.rho=1.0"]}


class InterruptedTeacher(ReplayTeacher):
    """Replays demos, but the person walks away (Ctrl-C) at the ``at``-th query."""

    def __init__(self, demos, at):
        super().__init__(demos)
        self.at, self.calls = at, 0

    def demonstrate(self, start, label=""):
        self.calls += 1
        if self.calls == self.at:
            raise KeyboardInterrupt
        return super().demonstrate(start, label)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["clfd", "early"])
def test_interrupted_human_session_resumes_with_its_demos(fns, tmp_path, method, tiny):
    f = fns("ReachWithObstacleV0")
    starts = jax.vmap(f.env.start_line)(np.linspace(-0.12, 0.12, 6).astype(np.float32))
    demos = jax.tree.map(np.asarray, f.demos(starts, jax.random.split(jax.random.PRNGKey(0), 6), 0.0, 0.5))
    cfg = load_config(None, [*paper_setting("reach_v0", method),
                             *tiny(method, *HUMAN, *METHOD[method], f"run.out_dir={tmp_path}")])
    with pytest.raises(KeyboardInterrupt):
        runner.run(cfg, progress=False, teacher=InterruptedTeacher(demos, at=2))
    run_dir = tmp_path / f"reach_v0_{method}_s0"
    rows = [json.loads(x) for x in (run_dir / "human_queries.jsonl").read_text().splitlines()]
    assert len(rows) == 1 and rows[0]["success"]
    kept = demos_of(run_dir, f.env)
    np.testing.assert_allclose(kept.states[0, 0], demos.states[0, 0])
    summary = runner.run(cfg, progress=False, resume=True, teacher=ReplayTeacher(demos), stop_after_budget=True)
    rows = [json.loads(x) for x in (run_dir / "human_queries.jsonl").read_text().splitlines()]
    assert [r["query"] for r in rows] == [1, 2, 3] and all(r["success"] for r in rows)
    # the resumed run fed demos 2 and 3 (the first was kept from before the interruption)
    for i, r in enumerate(rows):
        np.testing.assert_allclose(r["start"], demos.states[i, 0], atol=1e-6)
    assert len(summary["queries"]) == 3 and summary["env_steps"] < 100000  # stopped after the budget
    train_rows = metrics_log.read(run_dir / "metrics.jsonl", "train")
    assert sum(r.get("human_queries", 0) for r in train_rows) == 3
    assert all("human_query_start" not in r for r in train_rows)
