"""A result another protocol already has: a method no protocol changes (``config.protocol_free``:
clfd) runs the same under every protocol, so the comparison commands use its finished result in
the other protocol's folder (``config.under_other_protocols``: ``runs/reproduce/shared`` ->
``runs/reproduce/paper``) instead of running it again: ``record`` for ``compare``'s learning-curve
records, ``sweep_root`` for ``reproduce``'s sweeps. The same runs: the same config file (or none:
the defaults), the same overrides but the protocol's (``config.runs_of``; the task and method are
overrides, ``config.paper_setting``), the seeds asked for.
"""

from __future__ import annotations

import json
import pathlib
from typing import Callable

import yaml

from clfd_jax.config import runs_of, under_other_protocols
from clfd_jax.core.grid import Grid


def same_runs(config: str | None, overrides, other_config: str | None, other_overrides) -> bool:
    """Whether two results come from one config file (None: the defaults) and the same overrides,
    protocol aside."""
    def file(c: str | None):  # its folder and name: the same file in another checkout
        return None if c is None else pathlib.Path(c).parts[-2:]

    return (file(config), runs_of(overrides)) == (file(other_config), runs_of(other_overrides))


def _first(out: pathlib.Path, method: str, protocol: str, holds: Callable[[pathlib.Path], bool]) -> pathlib.Path | None:
    """The first of ``out``'s folders under the other protocols that ``holds`` the result."""
    return next((there for there in under_other_protocols(out, method, protocol) if holds(there)), None)


def record(out: pathlib.Path, method: str, protocol: str, overrides: list[str],
           seeds: list[int]) -> pathlib.Path | None:
    """For a method not yet recorded in ``out``: its record ``<method>.json`` under another protocol
    that holds these seeds of the same runs (the defaults with ``overrides``); else None."""
    name = f"{method}.json"
    if (out / name).exists():
        return None

    def holds(there: pathlib.Path) -> bool:
        if not (there / name).is_file():
            return False
        rec = json.loads((there / name).read_text())
        return (same_runs(rec["config"], rec["overrides"], None, overrides)
                and {str(s) for s in seeds} <= set(rec["seeds"]))

    there = _first(out, method, protocol, holds)
    return None if there is None else there / name


def sweep_root(out: pathlib.Path, grid: Grid, method: str, protocol: str) -> pathlib.Path:
    """Where the (task, method) sweep of ``grid`` is, or is to be run: ``out``, unless it has not
    finished there but has under another protocol, with the same runs and seeds."""
    def finished(root: pathlib.Path) -> bool:
        return (root / grid.name / "summary.json").is_file()

    def holds(there: pathlib.Path) -> bool:
        if not finished(there):
            return False
        saved = Grid.from_dict(yaml.safe_load((there / grid.name / "sweep.yaml").read_text())["grid"])
        return same_runs(saved.config, saved.overrides, grid.config, grid.overrides) and saved.axes == grid.axes

    return out if finished(out) else _first(out, method, protocol, holds) or out
