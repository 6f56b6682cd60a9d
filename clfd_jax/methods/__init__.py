"""Learning methods: each decides where training episodes start and which demos enter D.

A method is one module with a class that implements ``base.Method`` (its ``name``, traced
``Hparams``, the ``config_keys`` it reads, ``learner``, ``hparams``, ``max_demos``, ``init``,
``iteration``, ``progress``, ``artifacts``), listed once in ``REGISTRY`` below (``clfd_jax.config.METHODS`` is
derived from it), and a config file per task. Everything shared (roll-outs, buffers, learner
updates) is ``steps.Steps``, which the Trainer hands to ``iteration``; who answers a query is a
``demonstrators.Demonstrator``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from clfd_jax.methods.base import SHARED_KEYS, Method
from clfd_jax.methods.clfd import CLfD
from clfd_jax.methods.early import Early
from clfd_jax.methods.offline import DDPGfDBC, OfflineDemos
from clfd_jax.methods.steps import Steps

if TYPE_CHECKING:
    from clfd_jax.schema import Config

REGISTRY: dict[str, type[Method]] = {m.name: m for m in (OfflineDemos, CLfD, Early, DDPGfDBC)}


def make(cfg: Config, env) -> Method:
    try:
        cls = REGISTRY[cfg.method.name]
    except KeyError:
        raise ValueError(f"unknown method {cfg.method.name!r}; valid methods: {', '.join(REGISTRY)}") from None
    return cls(cfg, env)


def config_keys(cfg: Config) -> frozenset[str]:
    """Every config key a run of ``cfg`` reads; a bare section name stands for all its keys."""
    return frozenset((*SHARED_KEYS, *REGISTRY[cfg.method.name].config_keys(cfg)))


def reads(keys: frozenset[str], key: str) -> bool:
    """Whether ``key`` ("section.name") is among ``keys`` (``config_keys``)."""
    return key in keys or key.split(".")[0] in keys


__all__ = ["REGISTRY", "SHARED_KEYS", "Method", "Steps", "config_keys", "make", "reads"]
