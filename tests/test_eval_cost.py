"""Where a clfd run's evaluation steps go, on committed PushV0 runs (Algorithm 1 as written)."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from clfd_jax.analysis import eval_cost, run_table

DATA = pathlib.Path(__file__).parents[1] / "docs" / "data" / "push-v0-clfd-cpu"


def _rows(name, data=DATA):
    return [json.loads(line) for line in (data / name / "metrics.jsonl").read_text().splitlines() if line.strip()]


def test_unreached_candidates_fill_the_evaluation_budget():
    c = eval_cost.cost(_rows("centre"), 0.7)
    assert c["share_candidate_eval"] > 0.6
    assert c["share_of_candidate_eval"]["q=0"] > 0.7 and c["share_of_candidate_eval"]["q>=w"] < 0.05
    shares = c["share_candidate_eval"] + c["share_post_eval"] + c["share_training"]
    assert shares == pytest.approx(1.0, abs=0.02)  # the rest: queried demos' steps


def test_rows_of_another_method_are_refused():
    with pytest.raises(ValueError, match="no clfd iteration rows"):
        eval_cost.cost([{"kind": "train", "env_steps": 10}], 0.7)


HUMAN_PACE = DATA.parent / "push-v0-clfd-cpu-human-pace"


def test_a_run_read_at_a_budget_is_the_run_of_that_budget():
    """Reading the 347k-step run up to 30k gives its rows as a 30k-budget run writes them: up to
    the iteration that crosses the budget, then that iteration's evaluation."""
    rows = _rows("alg1_s0", HUMAN_PACE)
    cut = run_table.within_budget(rows, 30000)
    assert cut[-1]["kind"] == "eval" and cut[-1]["env_steps"] == cut[-2]["env_steps"] >= 30000
    assert all(r["env_steps"] < 30000 for r in cut[:-2] if r["kind"] == "train")
    goal = np.array([0.1, 0.0])
    r = run_table.row(cut, 0.7, goal)
    full = run_table.row(rows, 0.7, goal)
    assert r["env_steps"] < 40000 < full["env_steps"]
    assert r["stage"] <= r["base_length"] and 0 <= r["eval_best"] <= 1
    assert 0 <= r["mastered_cm"] <= full["mastered_cm"] < 40


def test_the_table_names_a_missing_run_folder(tmp_path):
    with pytest.raises(SystemExit, match="does not exist"):
        run_table.main([str(tmp_path)])
