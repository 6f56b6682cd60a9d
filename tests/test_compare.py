"""The comparison command end to end on one tiny method: record, figure, table, continuation."""

from __future__ import annotations

import json

from clfd_jax import compare

RUN = ["run.total_env_steps=60", "run.eval_every=30", "run.eval_episodes=4"]


def test_compare_writes_figure_and_table_and_continues(tmp_path, capsys, tiny):
    table = compare.main(["--task", "reach_v0", "--seeds", "1", "--methods", "awac", "--out", str(tmp_path), *tiny("awac", *RUN)])
    assert "| awac | 1 |" in table
    assert (tmp_path / "comparison.png").stat().st_size > 0
    assert (tmp_path / "table.md").read_text().startswith("Protocol: paper.\n\n| method |")
    record = json.loads((tmp_path / "awac.json").read_text())
    assert list(record["seeds"]) == ["0"] and record["seeds"]["0"]["env_steps"] >= 60
    capsys.readouterr()
    compare.main(["--task", "reach_v0", "--seeds", "1", "--methods", "awac", "--out", str(tmp_path), *tiny("awac", *RUN)])
    assert '"seed": 0' not in capsys.readouterr().out  # nothing was rerun
