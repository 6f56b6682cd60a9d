"""metrics.jsonl is strict JSON: a value undefined for a row (NaN, e.g. clfd's selected_success
when no candidate is left) is null there, and TensorBoard gets no point for it (tensorboardX would
warn once per NaN)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clfd_jax.running import metrics_log


class _Recorder:
    def __init__(self):
        self.scalars = []

    def add_scalar(self, tag, value, step):
        self.scalars.append((tag, value, step))

    def close(self):
        pass


def strict_rows(path):
    """The file's rows, refusing NaN / Infinity tokens (which Python's json reads, but JSON has not)."""
    def refuse(token):
        raise ValueError(f"non-JSON token {token} in {path}")

    return [json.loads(line, parse_constant=refuse) for line in path.read_text().splitlines()]


def test_strict_rows_refuses_a_bare_nan(tmp_path):
    (tmp_path / "m.jsonl").write_text('{"a": NaN}\n')
    with pytest.raises(ValueError, match="non-JSON token NaN"):
        strict_rows(tmp_path / "m.jsonl")


def test_undefined_values_are_null_in_the_jsonl_and_absent_from_tensorboard(tmp_path):
    log = metrics_log.MetricsLog(tmp_path)
    log.tb.close()
    log.tb = _Recorder()
    log.write("train", {"env_steps": 100, "critic_loss": np.float32(2.5), "selected_success": np.float32(np.nan),
                        "stage": 3, "peak": float("inf"), "query_start": np.array([0.1, np.nan, 0.02], np.float32)})
    log.close()
    assert log.tb.scalars == [("train/critic_loss", 2.5, 100), ("train/stage", 3, 100)]
    (row,) = strict_rows(tmp_path / "metrics.jsonl")
    assert row["selected_success"] is None and row["peak"] is None and row["critic_loss"] == 2.5
    assert row["query_start"][1] is None and row["query_start"][0] == pytest.approx(0.1)
    assert metrics_log.read(tmp_path / "metrics.jsonl", "train") == [row]
