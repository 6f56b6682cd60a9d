"""The interfaces of a method: what the Trainer calls (``Method``; a method's class derives from
it, for its defaults) and the config keys every run reads whatever its method. An iteration runs
through ``steps.Steps``, which the Trainer builds and passes in, so no method calls the Trainer.
"""

from __future__ import annotations

import pathlib
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import jax

if TYPE_CHECKING:
    from clfd_jax.agents import Learner
    from clfd_jax.methods.steps import Steps
    from clfd_jax.schema import Config
    from envs.trajectory import Trajectory

# Read by the Trainer and the host loop for every method (a method's own may name a whole section).
SHARED_KEYS: tuple[str, ...] = (
    "run.name", "run.seed", "run.out_dir", "run.total_env_steps", "run.eval_every", "run.eval_episodes",
    "run.checkpoint_every", "env.task", "env.physics", "method.name", "method.protocol",
    "train.episodes_per_iteration", "train.rollout_chunk",
    "demos.pool_size", "demos.noise", "demos.speed", "demos.pool_path",  # the demo pool
    "learner.batch_size", "learner.demo_fraction", "learner.utd", "learner.buffer_capacity",  # updates and R
)


class Method(Protocol):
    """A learning method: where training episodes start and which demos enter D.

    ``hparams()`` is a pytree of traced values (a dataclass whose fields declare their config keys,
    ``clfd_jax.config_keys``; the class is ``Hparams``, None when the method has no traced knob);
    ``init`` returns the method's state and the demos [N, T] that go into D before training;
    ``iteration`` is one jitted training iteration; ``progress`` picks the fields of its metrics the
    run's progress bar shows (default: none); ``artifacts`` runs at the end of a run and returns
    facts for the summary (and writes its plots).
    """

    name: ClassVar[str]  # its ``method.name``
    baseline: ClassVar[bool]  # one of the methods the paper compares clfd with (``claims.BASELINES``)
    Hparams: ClassVar[type | None]

    def __init__(self, cfg: Config, env: Any) -> None: ...

    @classmethod
    def config_keys(cls, cfg: Config) -> tuple[str, ...]:
        """The config keys it and its learner read, beyond ``SHARED_KEYS``."""

    def learner(self, cfg: Config | None = None) -> Learner:
        """The run's learner; with ``cfg`` (one that differs from the run's only in traced knobs),
        the same learner with ``cfg``'s."""

    def hparams(self, cfg: Config | None = None) -> Any:
        """Its traced knobs as the run's config sets them, or ``cfg`` (a sweep point's)."""

    def max_demos(self) -> int:
        """Demo-buffer capacity, in episodes (static)."""

    def init(self, key: jax.Array, pool: Trajectory) -> tuple[Any, Trajectory]: ...

    def iteration(self, steps: Steps, state: Any, hp: Any) -> tuple[Any, dict[str, jax.Array]]: ...

    def progress(self, metrics: dict[str, Any]) -> dict[str, str]:
        """The progress bar's fields of an iteration's (host-side) metrics, beyond success and loss."""
        return {}

    def artifacts(self, state: Any, out_dir: pathlib.Path) -> dict: ...


@runtime_checkable
class AsksQueries(Protocol):
    """An active method (clfd, EARLY): it asks its ``demonstrator`` for demos. When that is a
    person (``demonstrator.in_graph`` false) an iteration only reports its queries (metrics
    ``human_query`` [Q] and ``human_query_start`` [Q, d]) and the host answers them between
    iterations through ``answer_queries``, the code the in-graph demonstrators go through."""

    demonstrator: Any  # ``clfd_jax.methods.demonstrators.Demonstrator``

    def answer_queries(self, steps: Steps, state: Any, starts: jax.Array, demos: Trajectory, want: jax.Array,
                       hp: Any, metrics: dict[str, jax.Array]) -> tuple[Any, dict[str, jax.Array]]:
        """Applies the demos [Q] answering the queries at ``starts`` [Q] where ``want`` (and the
        demo succeeded); returns the state and ``metrics`` updated with what changed."""


def answered_on_host(method: Method) -> bool:
    """Whether the run's queries go to a person between iterations (``clfd_jax.human.live``)."""
    return isinstance(method, AsksQueries) and not method.demonstrator.in_graph
