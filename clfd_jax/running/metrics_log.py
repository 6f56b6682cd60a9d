"""Run metrics: one JSON line per event in ``metrics.jsonl``, mirrored to TensorBoard.

A value that is not defined for a row (NaN: e.g. clfd's ``selected_success`` when no candidate
is left; or an infinity) is written as ``null``, so every line is strict JSON, and TensorBoard
gets no point for it (tensorboardX would warn once per NaN)."""

from __future__ import annotations

import json
import math
import pathlib
from typing import Any

import numpy as np


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [_finite_or_none(v) for v in value]
    return value


def to_python(value: Any) -> Any:
    """JSON-ready: numpy/JAX scalars become numbers, arrays become lists, NaN and +-inf None."""
    value = np.asarray(value)
    return _finite_or_none(value.item() if value.ndim == 0 else value.tolist())


class MetricsLog:
    """Appends rows ``{"kind": ..., **row}`` (undefined values as null); the scalar entries also go
    to TensorBoard (tensorboardX) as ``<kind>/<name>`` against ``row["env_steps"]``."""

    def __init__(self, out_dir: pathlib.Path):
        from tensorboardX import SummaryWriter

        path = out_dir / "metrics.jsonl"
        self.rows = len(path.read_text().splitlines()) if path.exists() else 0  # rows in the file so far
        self.file = open(path, "a")
        self.tb = SummaryWriter(str(out_dir / "tb"))

    def write(self, kind: str, row: dict[str, Any]) -> dict[str, Any]:
        row = {k: to_python(v) for k, v in row.items()}
        self.file.write(json.dumps({"kind": kind, **row}, allow_nan=False) + "\n")
        self.file.flush()
        self.rows += 1
        for k, v in row.items():
            if k != "env_steps" and isinstance(v, (int, float)):
                self.tb.add_scalar(f"{kind}/{k}", v, row["env_steps"])
        return row

    def close(self) -> None:
        self.file.close()
        self.tb.close()


def read(path: str | pathlib.Path, kind: str | None = None) -> list[dict[str, Any]]:
    """The rows of a ``metrics.jsonl`` (of one ``kind`` if given)."""
    rows = [json.loads(line) for line in pathlib.Path(path).read_text().splitlines() if line.strip()]
    return [r for r in rows if kind is None or r["kind"] == kind]
