"""Learners: pure-function RL agents (state in, new state and metrics out).

``Learner`` is the seam the Trainer calls through: one agent module's functions with its
static config bound in, so the Trainer never names an agent (AWAC is only its default).
``td_error`` is what EARLY's uncertainty reads, so EARLY works with any learner.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable


@dataclasses.dataclass(frozen=True)
class Learner:
    """An agent bound to its static config.

    init(key, obs_size, action_size) -> state
    update(state, batch, is_demo, key, hp) -> (state, metrics)  # is_demo: [B] bool, rows from D
    act(state, obs, key, deterministic) -> action                # deterministic: eval, may be traced
    td_error(state, batch, key, hp) -> [B]                      # |y - min_i Q_i(s, a)|, y: the learner's critic target
    batch: an ``awac.Batch`` or anything with its five fields (a ``Trajectory``: one episode's steps)
    hparams: the run's traced hyperparameters (``Trainer.hp.learner``)
    metrics: the flax dataclass ``update`` returns; scalar fields, one of them ``finite``,
    averaged over updates by the Trainer (``critic_loss`` is shown on the progress bar)
    """

    init: Callable[..., Any]
    update: Callable[..., tuple[Any, Any]]
    act: Callable[..., Any]
    td_error: Callable[..., Any]
    hparams: Any
    metrics: type
