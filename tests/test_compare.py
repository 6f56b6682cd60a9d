"""The comparison command end to end on one tiny method: record, figure, table, continuation
(on the point hand, ``conftest.POINT``: the command's plumbing, not the physics)."""

from __future__ import annotations

import json

import pytest

from clfd_jax import compare
from conftest import POINT

RUN = ["run.total_env_steps=60", "run.eval_every=30", "run.eval_episodes=4"]


def test_compare_writes_figure_and_table_and_continues(tmp_path, capsys, tiny):
    table = compare.main(["--task", "reach_v0", "--seeds", "1", "--methods", "awac", "--out", str(tmp_path),
                          *tiny("awac", *RUN, POINT)])
    assert "| awac | 1 |" in table
    assert (tmp_path / "comparison.png").stat().st_size > 0
    assert (tmp_path / "table.md").read_text().startswith("Protocol: paper.\n\n| method |")
    record = json.loads((tmp_path / "awac.json").read_text())
    assert list(record["seeds"]) == ["0"] and record["seeds"]["0"]["env_steps"] >= 60
    capsys.readouterr()
    compare.main(["--task", "reach_v0", "--seeds", "1", "--methods", "awac", "--out", str(tmp_path),
                  *tiny("awac", *RUN, POINT)])
    assert '"seed": 0' not in capsys.readouterr().out  # nothing was rerun


def test_clfd_recorded_under_the_other_protocol_is_tabled_not_run_again(tmp_path, monkeypatch):
    """clfd's config is the same under both protocols: its record of the same runs is reused."""
    from clfd_jax import reproduce
    from clfd_jax.core.grid import Grid

    steps = list(range(0, 60_001, 1000))
    point = {"run.seed": 0, "final_success": 1.0, "best_success": 1.0, "env_steps": 60_000, "env_steps_curve": steps,
             "success_curve": [0.0 if t < 20_000 else 1.0 for t in steps], "last_iteration": {},
             "diverged_at_step": None}
    paper = tmp_path / "paper" / "reach_v0"
    rec = reproduce.seed_record([point], Grid(name="r", config=None, overrides=(), axes=(("run.seed", (0,)),)), {})
    rec["overrides"] = ["env.task=reach_v0", "method.name=clfd", "method.protocol=paper", *RUN,
                        f"run.out_dir={paper / 'runs' / 'clfd'}"]
    paper.mkdir(parents=True)
    (paper / "clfd.json").write_text(json.dumps(rec))

    def must_not_run(config, seeds, overrides, *args, **kwargs):
        raise AssertionError(f"ran {overrides}")
    monkeypatch.setattr(compare, "run_seeds", must_not_run)
    shared = ["--task", "reach_v0", "--seeds", "1", "--methods", "clfd", "--protocol", "shared",
              "--out", str(tmp_path / "shared" / "reach_v0")]
    assert "| clfd | 1 |" in compare.main([*shared, *RUN])
    with pytest.raises(AssertionError, match="ran"):  # other runs (another budget): run, not reused
        compare.main([*shared, "run.total_env_steps=90", *RUN[1:]])
