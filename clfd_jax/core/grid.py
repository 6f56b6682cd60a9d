"""Sweep grids: values for traced hyperparameters, expanded into run configs that share one program.

Only traced knobs (``TRACED_KEYS``) may be swept, so that every point runs the same compiled
program; any other key is refused with the list of sweepable ones.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import pathlib
from typing import Any

import yaml

from clfd_jax import config_keys, methods
from clfd_jax.agents import LEARNERS
from clfd_jax.config import load_config
from clfd_jax.schema import BARE_ALIASES, Config, ConfigError, config_to_dict, parse_override

# Config keys whose values reach the compiled program only as traced arguments: the seed (the PRNG
# key) and every traced field of a method's or a learner's hyperparameters (``clfd_jax.config_keys``).
# A key that changes shapes or code (network widths, batch size, the task, the method) would need a
# program of its own.
TRACED_KEYS: tuple[str, ...] = tuple(dict.fromkeys((
    "run.seed",
    *config_keys.keys(*(m.Hparams for m in methods.REGISTRY.values() if m.Hparams is not None)),
    *(k for agent in LEARNERS.values() for k in agent.TRACED),
)))
# Traced at run time but also a static capacity: the program is built for the grid's largest value.
CAPACITY_KEYS: tuple[str, ...] = ("curriculum.demo_budget",)
GRID_KEYS = ("name", "config", "overrides", "grid")


def program_key(cfg: Config) -> dict:
    """What of ``cfg`` the compiled program depends on: everything but the run section (where
    and how long) and the traced knobs. Two configs with equal keys share one ``Trainer``."""
    traced = {tuple(k.split(".")) for k in TRACED_KEYS if k not in CAPACITY_KEYS}
    tree = config_to_dict(cfg)
    return {sec: {k: v for k, v in body.items() if (sec, k) not in traced} for sec, body in tree.items()
            if sec != "run"}


class GridError(ValueError):
    """A sweep grid file that is malformed or sweeps something that cannot be swept."""


@dataclasses.dataclass(frozen=True)
class Grid:
    """A sweep's points: each is the defaults, or the run config file named by ``config``, with the
    overrides and the point's values. As a file (``load_grid``):

        # configs/sweeps/reach_v0_w_delta_g.yaml
        overrides: [env.task=reach_v0, method.name=clfd, run.total_env_steps=40000]  # every point's (optional)
        grid:                                     # the cartesian product of these is the sweep
          curriculum.w: [0.5, 0.6, 0.7, 0.8, 0.9]
          curriculum.delta_g: [5, 10, 20]
          run.seed: [0, 1, 2]
    """

    name: str
    config: str | None  # the run config file; None: the defaults
    overrides: tuple[str, ...]
    axes: tuple[tuple[str, tuple[Any, ...]], ...]  # (key, values) in file order
    # each point's config, as ``load_grid`` checked it (None: loaded when first asked, ``configs``)
    checked: tuple[Config, ...] | None = dataclasses.field(default=None, compare=False, repr=False)

    def points(self) -> list[dict[str, Any]]:
        """Every combination of the axes' values, the last axis varying fastest."""
        keys = [k for k, _ in self.axes]
        return [dict(zip(keys, combo)) for combo in itertools.product(*(v for _, v in self.axes))]

    def point_overrides(self, point: dict[str, Any]) -> list[str]:
        """The grid's overrides that its method reads, then the point's values. A grid built in code
        for a comparison (``reproduce``) carries one set of overrides for every method, each
        reading what applies; a grid file and the sweep command line are checked like a single run
        (``load_grid``), so nothing is dropped from them unnoticed."""
        return [*self._read_overrides, *(f"{k}={json.dumps(v)}" for k, v in point.items())]

    @functools.cached_property
    def _read_overrides(self) -> tuple[str, ...]:
        keys = methods.config_keys(load_config(self.config, self.overrides, unread="ignore"))
        return tuple(o for o in self.overrides if methods.reads(keys, ".".join(parse_override(o)[:2])))

    @functools.cached_property
    def configs(self) -> tuple[Config, ...]:
        """Each point's config (``points()`` order), loaded once."""
        if self.checked is not None:
            return self.checked
        return tuple(load_config(self.config, self.point_overrides(p)) for p in self.points())

    def static_config(self) -> Config:
        """The config the sweep's one program is built from: the first point, with each
        capacity key at the grid's largest value."""
        cfg = self.configs[0]
        for key, values in self.axes:
            if key in CAPACITY_KEYS:
                section, name = key.split(".")
                cfg = dataclasses.replace(cfg, **{section: dataclasses.replace(getattr(cfg, section),
                                                                               **{name: max(values)})})
        return cfg

    def to_dict(self) -> dict:
        return {"name": self.name, "config": self.config, "overrides": list(self.overrides),
                "grid": {k: list(v) for k, v in self.axes}}

    @classmethod
    def from_dict(cls, d: dict) -> "Grid":
        """The inverse of ``to_dict`` (a sweep folder's ``sweep.yaml``)."""
        return cls(name=d["name"], config=d["config"], overrides=tuple(d["overrides"]),
                   axes=tuple((k, tuple(v)) for k, v in d["grid"].items()))


def load_grid(path: str | pathlib.Path, config: str | None = None, overrides: tuple[str, ...] = ()) -> Grid:
    """Reads and checks a grid file; ``config`` / ``overrides`` (from the command line) replace
    the file's config and are appended to its overrides. An override of a key the grid sweeps is
    refused: the grid's values would silently replace it."""
    path = pathlib.Path(path)
    if not path.is_file():
        known = sorted(str(p) for p in pathlib.Path("configs/sweeps").glob("*.yaml"))
        raise GridError(f"grid file {str(path)!r} not found; grids in configs/sweeps: {', '.join(known) or 'none'}")
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise GridError(f"malformed YAML in {path}: {e}") from None
    if not isinstance(doc, dict):
        raise GridError(f"{path}: the top level must be a mapping with keys {', '.join(GRID_KEYS)}")
    unknown = set(doc) - set(GRID_KEYS)
    if unknown:
        raise GridError(f"{path}: unknown keys {sorted(unknown)}; allowed: {', '.join(GRID_KEYS)}")
    config = config or doc.get("config")
    if config is not None and not isinstance(config, str):
        raise GridError(f"{path}: `config` must be the path of a run config file, got {config!r}")
    file_overrides = doc.get("overrides") or []
    if not isinstance(file_overrides, list) or not all(isinstance(o, str) for o in file_overrides):
        raise GridError(f"{path}: `overrides` must be a list of section.key=value strings")
    body = doc.get("grid")
    if not isinstance(body, dict) or not body:
        raise GridError(f"{path}: `grid` must map at least one key to a list of values, e.g. curriculum.w: [0.5, 0.7]")
    axes = []
    for key, values in body.items():
        if key not in TRACED_KEYS:
            raise GridError(
                f"{path}: {key!r} cannot be swept in one compiled program (it is not a traced hyperparameter); "
                f"sweepable keys: {', '.join(TRACED_KEYS)}. Run separate sweeps (or train.py runs) for it"
            )
        if not isinstance(values, list) or not values:
            raise GridError(f"{path}: grid.{key} must be a non-empty list of values, got {values!r}")
        if len(set(map(json.dumps, values))) != len(values):
            raise GridError(f"{path}: grid.{key} repeats a value: {values}")
        axes.append((key, tuple(values)))
    grid = Grid(name=str(doc.get("name") or path.stem), config=config,
                overrides=(*file_overrides, *overrides), axes=tuple(axes))
    swept = dict(grid.axes)
    for i, override in enumerate(grid.overrides):
        key = override.split("=", 1)[0].strip()
        key = BARE_ALIASES.get(key, key)
        if key in swept:
            where = "the command line" if i >= len(file_overrides) else f"the grid file's overrides ({path})"
            raise GridError(
                f"{override!r} on {where} sets {key}, which the grid sweeps over {list(swept[key])}: every point "
                f"would run the grid's values instead; drop it, or sweep other values with a grid file of your own"
            )
    # Every point must be a valid config, each override read by its method, as in a single run: a
    # swept key the method never reads (``early.rho`` for clfd) would make its points copies.
    try:
        configs = tuple(load_config(grid.config, [*grid.overrides, *(f"{k}={json.dumps(v)}" for k, v in point.items())])
                        for point in grid.points())
    except ConfigError as e:
        raise GridError(f"{path}: a grid point is not a valid config: {e}") from None
    # Every override is read (or the check above refused it), so these are the points' configs
    # (``Grid.configs``): kept, not loaded again.
    return dataclasses.replace(grid, checked=configs)
