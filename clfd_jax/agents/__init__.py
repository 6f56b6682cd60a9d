"""Learners: pure-function RL agents (state in, new state and metrics out).

One module per agent (``awac``, ``sac``, ``ddpgfd_bc``), each built on the shared ``networks``
(MLP, critic ensemble, batch) and ``optim`` (Adam step, Polyak update), each ending in the config
keys it reads (``KEYS``, the traced ones ``TRACED``) and ``learner(cfg)``, which binds its
functions and static config from a run config into a ``Learner`` (``learner.Bound``).
``Learner`` is the seam the Trainer calls through, so the Trainer never names an agent;
``td_error`` is what EARLY's uncertainty reads, so EARLY works with any learner. A method picks
its learner (``Method.learner``); ``LEARNERS`` lists them all by name.
"""

from __future__ import annotations

from clfd_jax.agents import awac, ddpgfd_bc, sac
from clfd_jax.agents.learner import Bound, Learner

# name -> module with ``learner(cfg)``, ``KEYS``, ``TRACED``
LEARNERS = {"awac": awac, "ddpgfd_bc": ddpgfd_bc, "sac": sac}

__all__ = ["LEARNERS", "Bound", "Learner"]
