"""Settings dataclasses that declare, field by field, the config key each value comes from.

    @struct.dataclass
    class CLfDHparams:
        w: jax.Array = config_keys.field("curriculum.w", jnp.float32)

``from_config(CLfDHparams, cfg)`` builds one from a run config, ``keys(CLfDHparams)`` lists the
keys it reads. The declaration beside the field is the one place a key is tied to the code that
reads it: the sweepable keys (``grid.TRACED_KEYS``) and the keys each method reads (the check
that refuses a key a run would ignore, ``clfd_jax.config.load_config``) are derived from it.
A field declared with a ``dtype`` becomes a traced array of that dtype (a sweep vmaps over it);
one without stays a Python value (a static setting that fixes shapes or code).

This module imports nothing of the project, so the agents can use it without knowing the config.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax.numpy as jnp

_KEY, _DTYPE = "config_key", "config_dtype"


def field(key: str, dtype: Any = None, **kwargs) -> Any:
    """A dataclass field read from config key ``key`` ("section.name"); ``dtype``: a traced value
    (``jnp.asarray(value, dtype)``). ``kwargs`` go to ``dataclasses.field`` (e.g. ``default``)."""
    return dataclasses.field(**kwargs, metadata={_KEY: key, _DTYPE: dtype, "pytree_node": True})


def keys(*classes: type) -> tuple[str, ...]:
    """The config keys the fields of ``classes`` are read from, in field order, each once."""
    found = [f.metadata[_KEY] for cls in classes for f in dataclasses.fields(cls) if _KEY in f.metadata]
    return tuple(dict.fromkeys(found))


def value(cfg: Any, key: str) -> Any:
    """``cfg.<section>.<name>`` for ``key`` = "section.name"."""
    section, name = key.split(".")
    return getattr(getattr(cfg, section), name)


def from_config(cls: type, cfg: Any, **given: Any) -> Any:
    """``cls`` with each declared field read from ``cfg`` (traced ones as arrays of their dtype);
    ``given`` replaces the config's value of a field computed from more than its key (e.g. a
    default that depends on the task). Undeclared fields keep their defaults."""
    kwargs = {}
    for f in dataclasses.fields(cls):
        if _KEY not in f.metadata:
            continue
        v = given[f.name] if f.name in given else value(cfg, f.metadata[_KEY])
        kwargs[f.name] = v if f.metadata[_DTYPE] is None else jnp.asarray(v, f.metadata[_DTYPE])
    return cls(**kwargs)
