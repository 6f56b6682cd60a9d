"""Who answers a query (``curriculum.demonstrator``): a ``Demonstrator`` maps (the run's demo pool,
a start, a key) to a demo, the padded ``Trajectory`` every demo and roll-out uses.

- ``pool``: from the demo pool, in the method's own answer mode (clfd: the partial demo from the
  pool state closest to the start; EARLY: the pool demo whose start is closest), the paper's
  simulated protocol;
- ``oracle``: the scripted expert from exactly the start, at the run's human-like noise and speed;
- ``human``: a person, outside the graph (``in_graph`` false): an iteration only reports its
  queries and the host answers them between iterations (``clfd_jax.human.live``) through the
  method's own answer function, the one the in-graph demonstrators go through; what a method
  asks before training (clfd's base demo) comes from the pool.

A method asks ``make(cfg, env, from_pool)`` for its demonstrator and never looks at its name.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, Callable, Protocol

import jax

from envs import oracle
from envs.trajectory import Trajectory

if TYPE_CHECKING:
    from clfd_jax.schema import Config

PoolAnswer = Callable[[Trajectory, jax.Array], Trajectory]  # (pool, start) -> demo


class Demonstrator(Protocol):
    in_graph: bool  # False: the queries are answered on the host, between iterations

    def __call__(self, pool: Trajectory, start: jax.Array, key: jax.Array) -> Trajectory: ...


@dataclasses.dataclass(frozen=True)
class FromPool:
    answer: PoolAnswer
    in_graph = True

    def __call__(self, pool, start, key):
        return self.answer(pool, start)


@dataclasses.dataclass(frozen=True)
class Oracle:
    env: Any
    noise: float
    speed: float
    in_graph = True

    def __call__(self, pool, start, key):
        return oracle.demonstrate(self.env, start, key, self.noise, self.speed)


@dataclasses.dataclass(frozen=True)
class Person:
    before_training: FromPool  # the demos a method takes before the person is asked
    in_graph = False

    def __call__(self, pool, start, key):
        return self.before_training(pool, start, key)


def _oracle(cfg: Config, env, from_pool: PoolAnswer) -> Oracle:
    return Oracle(env, *oracle.human_like(env, cfg.demos.noise, cfg.demos.speed))


# name -> (constructor, config keys it reads beyond the shared ones)
REGISTRY: dict[str, tuple[Callable[..., Demonstrator], tuple[str, ...]]] = {
    "pool": (lambda cfg, env, from_pool: FromPool(from_pool), ()),
    "oracle": (_oracle, ()),
    "human": (lambda cfg, env, from_pool: Person(FromPool(from_pool)), ("human",)),
}


def make(cfg: Config, env, from_pool: PoolAnswer) -> Demonstrator:
    """The run's demonstrator; ``from_pool``: the method's answer mode for pool demos."""
    return REGISTRY[cfg.curriculum.demonstrator][0](cfg, env, from_pool)


def config_keys(cfg: Config) -> tuple[str, ...]:
    """The config keys a method that asks a demonstrator reads for it."""
    return ("curriculum.demonstrator", *REGISTRY[cfg.curriculum.demonstrator][1])
