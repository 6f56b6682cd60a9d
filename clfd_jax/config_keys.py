"""Settings dataclasses that declare, field by field, which config keys they read.

    @struct.dataclass
    class CLfDHparams:
        SECTION = "curriculum"
        w: jax.Array = config_keys.field(jnp.float32)   # reads curriculum.w, traced as float32

A field reads the key of its own name in its class's ``SECTION`` (or its own ``section=``); the
key's type, default, range and help are the schema's, so a settings class says only which keys it
reads and which are traced (declared with a ``dtype``: an array a sweep vmaps over; without, a
static Python value). ``from_config(cls, cfg)`` builds one, ``keys(cls)`` lists its keys, from
which the sweepable keys and the keys each method reads are derived. It imports nothing of the
project, so the agents can use it without knowing the config.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax.numpy as jnp

_SECTION, _DTYPE = "config_section", "config_dtype"


def field(dtype: Any = None, *, section: str | None = None, **kwargs) -> Any:
    """A dataclass field read from the config key ``<section>.<its name>`` (``section``: the class's
    ``SECTION`` unless given); ``dtype``: a traced value (``jnp.asarray(value, dtype)``). ``kwargs``
    go to ``dataclasses.field``."""
    return dataclasses.field(**kwargs, metadata={_SECTION: section, _DTYPE: dtype, "pytree_node": True})


def declared(cls: type) -> dict[str, tuple[str, Any]]:
    """{field name: (its config key, its dtype or None)} of the declared fields of ``cls``."""
    return {f.name: (f"{f.metadata[_SECTION] or cls.SECTION}.{f.name}", f.metadata[_DTYPE])
            for f in dataclasses.fields(cls) if _DTYPE in f.metadata}


def keys(*classes: type) -> tuple[str, ...]:
    """The config keys the fields of ``classes`` are read from, in field order, each once."""
    return tuple(dict.fromkeys(key for cls in classes for key, _ in declared(cls).values()))


def value(cfg: Any, key: str) -> Any:
    """``cfg.<section>.<name>`` for ``key`` = "section.name"."""
    section, name = key.split(".")
    return getattr(getattr(cfg, section), name)


def from_config(cls: type, cfg: Any, **given: Any) -> Any:
    """``cls`` with each declared field read from ``cfg`` (traced ones as arrays of their dtype);
    ``given`` replaces the config's value of a field computed from more than its key (e.g. a
    default that depends on the task). Undeclared fields keep their defaults."""
    kwargs = {}
    for name, (key, dtype) in declared(cls).items():
        v = given[name] if name in given else value(cfg, key)
        kwargs[name] = v if dtype is None else jnp.asarray(v, dtype)
    return cls(**kwargs)
