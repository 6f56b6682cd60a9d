"""metrics.jsonl keeps every value; TensorBoard gets only the finite scalars (a NaN means "not
measured here", and tensorboardX would warn once per NaN)."""

from __future__ import annotations

import math

from clfd_jax import metrics_log


class _Recorder:
    def __init__(self):
        self.scalars = []

    def add_scalar(self, tag, value, step):
        self.scalars.append((tag, value, step))

    def close(self):
        pass


def test_nan_stays_in_the_jsonl_and_stays_out_of_tensorboard(tmp_path):
    log = metrics_log.MetricsLog(tmp_path)
    log.tb.close()
    log.tb = _Recorder()
    log.write("train", {"env_steps": 100, "critic_loss": 2.5, "selected_success": float("nan"), "stage": 3})
    log.close()
    assert log.tb.scalars == [("train/critic_loss", 2.5, 100), ("train/stage", 3, 100)]
    (row,) = metrics_log.read(tmp_path / "metrics.jsonl", "train")
    assert math.isnan(row["selected_success"]) and row["critic_loss"] == 2.5
