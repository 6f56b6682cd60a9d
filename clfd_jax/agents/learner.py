"""The seam the Trainer calls a learner through: ``Learner``, and ``Bound``, which makes one of an
agent module's pure functions and its static config."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Protocol

import jax


class Learner(Protocol):
    """An agent bound to its static config.

    batch: a ``networks.Batch`` or anything with its five fields (a ``Trajectory``: one episode's steps)
    hparams: the run's traced hyperparameters (``Trainer.hp.learner``)
    metrics: the flax dataclass ``update`` returns; scalar fields, one of them ``finite``,
    averaged over updates by the Trainer (``critic_loss``, where there is one, is shown on the progress bar)
    divergence_advice: what to change when its losses become NaN/inf, a clause naming config keys
    that this learner reads (``"lower learner.actor_lr / ..."``), for the run's error message
    """

    hparams: Any
    metrics: type
    divergence_advice: str

    def init(self, key: jax.Array, obs_size: int, action_size: int) -> Any: ...

    def update(self, state: Any, batch: Any, is_demo: jax.Array, key: jax.Array, hp: Any) -> tuple[Any, Any]:
        """(state, metrics); ``is_demo``: [B] bool, the rows drawn from D."""

    def act(self, state: Any, obs: jax.Array, key: jax.Array, deterministic: bool | jax.Array) -> jax.Array:
        """``deterministic``: the evaluation action (may be traced)."""

    def td_error(self, state: Any, batch: Any, key: jax.Array, hp: Any) -> jax.Array:
        """[B] |y - min_i Q_i(s, a)|, y: the learner's own critic target."""

    @property
    def offline_updates(self) -> int:
        """Updates on the demo buffer alone before the first roll-out (0: none)."""

    @property
    def offline_batch_size(self) -> int | None:
        """Transitions per offline-phase update (None: the online batch size)."""


@dataclasses.dataclass(frozen=True, eq=False)
class Bound:
    """A ``Learner`` made of an agent's functions, each taking the static config last:
    ``init(key, obs_size, action_size, static)``, ``update(state, batch, is_demo, key, hp, static)``,
    ``act(state, obs, key, static, deterministic)``, ``td_error(state, batch, key, hp, static)``."""

    init_fn: Callable[..., Any]
    update_fn: Callable[..., tuple[Any, Any]]
    act_fn: Callable[..., jax.Array]
    td_error_fn: Callable[..., jax.Array]
    static: Any
    hparams: Any
    metrics: type
    divergence_advice: str

    def init(self, key, obs_size, action_size):
        return self.init_fn(key, obs_size, action_size, self.static)

    def update(self, state, batch, is_demo, key, hp):
        return self.update_fn(state, batch, is_demo, key, hp, self.static)

    def act(self, state, obs, key, deterministic):
        return self.act_fn(state, obs, key, self.static, deterministic)

    def td_error(self, state, batch, key, hp):
        return self.td_error_fn(state, batch, key, hp, self.static)

    @property
    def offline_updates(self) -> int:
        """Updates on the demo buffer alone before the first roll-out (an offline phase, as
        AWAC's ``learner.offline_updates``); 0 for a learner whose config has none."""
        return int(getattr(self.static, "offline_updates", 0))

    @property
    def offline_batch_size(self) -> int | None:
        """Transitions per offline-phase update (AWAC's ``learner.offline_batch_size``); None:
        the online batch size."""
        return getattr(self.static, "offline_batch_size", None)
