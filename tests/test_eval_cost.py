"""Where a clfd run's evaluation steps go, on committed PushV0 runs (Algorithm 1 as written)."""

from __future__ import annotations

import json
import pathlib

import pytest

from clfd_jax.analysis import eval_cost

DATA = pathlib.Path(__file__).parents[1] / "docs" / "data" / "push-v0-clfd-cpu"


def _rows(name):
    return [json.loads(line) for line in (DATA / name / "metrics.jsonl").read_text().splitlines() if line.strip()]


def test_unreached_candidates_fill_the_evaluation_budget():
    c = eval_cost.cost(_rows("centre"), 0.7)
    assert c["share_candidate_eval"] > 0.6
    assert c["share_of_candidate_eval"]["q=0"] > 0.7 and c["share_of_candidate_eval"]["q>=w"] < 0.05
    shares = c["share_candidate_eval"] + c["share_post_eval"] + c["share_training"]
    assert shares == pytest.approx(1.0, abs=0.02)  # the rest: queried demos' steps


def test_rows_of_another_method_are_refused():
    with pytest.raises(ValueError, match="no clfd iteration rows"):
        eval_cost.cost([{"kind": "train", "env_steps": 10}], 0.7)
