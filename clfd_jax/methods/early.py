"""EARLY (Hou et al., HAI 2024): query a demo from the start of the most uncertain recent episode.

One ``iteration``, in-graph (fixed shapes, vmappable over runs): ``train.episodes_per_iteration``
training episodes with their updates; for each in turn (``decide``, EARLY's code's order) its
uncertainty U (``episode_uncertainty``) against the FIFO pool of the last ``early.pool_size``
(U, s_0) pairs, a query if the pool is full, U is at or above its rho-quantile from the top and
budget is left; then one vmapped answer of the iteration's queries by the demonstrator (a person's
from the host, ``answer_queries``), successful demos into D and trained on. With one episode per
iteration (the ``paper`` protocol) each decision sees the critics after that episode's updates, as
EARLY's code does; with more, after all of the iteration's updates. Where the reference is silent:
D starts with ONE pool demo (closest to the start line's centre; balanced batches need a non-empty
D), counted neither in the budget nor in env steps; a failed oracle demo is discarded without
using the budget or counting its steps (as in clfd).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
from flax import struct

from clfd_jax import config_keys
from clfd_jax.agents import awac, buffers, sac
from clfd_jax.methods import demonstrators, queries
from clfd_jax.methods.base import Method
from envs import demo_pool
from envs.trajectory import Trajectory

if TYPE_CHECKING:
    from clfd_jax.agents import Learner
    from clfd_jax.schema import Config

# float32 rho * size can land just below an integer (0.35 * 20 = 6.9999995); EARLY's reference
# code computes int(size * rho) in float64, which this tolerance reproduces for decimal rho.
_FLOOR_TOLERANCE = 1e-4


# --------------------------------------------------------------------------- pure rules


@struct.dataclass
class UncertaintyPool:
    """FIFO of the last P (U, s_0) pairs; the newest is at index P - 1, empty slots hold -inf."""

    u: jax.Array  # [P] float32
    start: jax.Array  # [P, start_size]
    count: jax.Array  # () int32, pairs held (at most P)

    @classmethod
    def create(cls, size: int, start_size: int) -> UncertaintyPool:
        return cls(u=jnp.full((size,), -jnp.inf, jnp.float32), start=jnp.zeros((size, start_size), jnp.float32),
                   count=jnp.zeros((), jnp.int32))

    @property
    def full(self) -> jax.Array:
        return self.count >= self.u.shape[-1]


def push(pool: UncertaintyPool, u: jax.Array, start: jax.Array) -> UncertaintyPool:
    """Appends (u, start), evicting the oldest pair once the pool is full."""
    return pool.replace(
        u=jnp.roll(pool.u, -1).at[-1].set(u), start=jnp.roll(pool.start, -1, axis=0).at[-1].set(start),
        count=jnp.minimum(pool.count + 1, pool.u.shape[-1]),
    )


def threshold_index(size: int, rho: jax.Array) -> jax.Array:
    """max(int(size * rho) - 1, 0): the rank (descending) of the threshold in the pool."""
    return jnp.maximum(jnp.floor(size * rho + _FLOOR_TOLERANCE).astype(jnp.int32) - 1, 0)


def threshold(pool: UncertaintyPool, rho: jax.Array) -> jax.Array:
    """The rho-quantile of the pool's U from the top (meaningful once the pool is full)."""
    return jnp.sort(pool.u)[::-1][threshold_index(pool.u.shape[-1], rho)]


def wants_query(pool: UncertaintyPool, u: jax.Array, rho: jax.Array, n_queried: jax.Array, budget: jax.Array):
    """EARLY's rule for an episode of uncertainty ``u`` against the pool as it stood before it:
    a full pool, u at or above its rho-quantile from the top, budget left."""
    return pool.full & (u >= threshold(pool, rho)) & (n_queried < budget)


def query_start(pool: UncertaintyPool) -> jax.Array:
    """s_0 of the highest U in the pool (the oldest of equal ones, as numpy's argmax)."""
    return pool.start[jnp.argmax(pool.u)]


def decide(pool: UncertaintyPool, u: jax.Array, start: jax.Array, rho: jax.Array, n_queried: jax.Array,
           budget: jax.Array) -> tuple[UncertaintyPool, jax.Array, jax.Array]:
    """One episode in EARLY's code's order: the query decision against the pool before the
    episode, then the episode's (U, s_0) enters the pool; the queried start is the s_0 of the
    highest U among the pool before and the episode itself (EARLY takes the argmax over 21
    entries before evicting the oldest). A queried entry stays in the pool with its U (EARLY's
    code leaves it, its re-estimation commented out), so it can be queried again until evicted.
    Returns (pool after, want, queried start)."""
    want = wants_query(pool, u, rho, n_queried, budget)
    best = jnp.where(u > jnp.max(pool.u), start, query_start(pool))
    return push(pool, u, start), want, best


def valid_mean(x: jax.Array, valid: jax.Array) -> jax.Array:
    """Mean of x over the real steps (``valid``) of an episode [T]."""
    valid = valid.astype(x.dtype)
    return jnp.sum(x * valid) / jnp.maximum(jnp.sum(valid), 1.0)


def episode_uncertainty(learner_state, traj: Trajectory, key: jax.Array, hp, learner: Learner) -> jax.Array:
    """U = mean_t |y_t - min_i Q_i(s_t, a_t)| over the real steps of one episode [T], y_t the
    learner's own critic target (``learner.td_error``): r_t + gamma (1 - d_t) V'(s_{t+1}) with
    V'(s') = V_target(s') for SAC-v1 (EARLY's definition), min_i Q_target_i(s', a'), a' ~ pi(s') for
    AWAC, min_i Q_target_i(s', pi_target(s')) for DDPGfD-BC. ``learner``: the run's ``Learner``."""
    return valid_mean(learner.td_error(learner_state, traj, key, hp), traj.valid)


# --------------------------------------------------------------------------- the method


@struct.dataclass
class EarlyHparams:
    SECTION = "early"
    rho: jax.Array = config_keys.field(jnp.float32)
    # at most curriculum.demo_budget of the program (the static capacity)
    demo_budget: jax.Array = config_keys.field(jnp.int32, section="curriculum")


@struct.dataclass
class EarlyState:
    uncertainty: UncertaintyPool
    n_queried: jax.Array  # () int32
    query_starts: jax.Array  # [N_d, start_size] queried starts in order (nan: not yet)
    query_env_steps: jax.Array  # [N_d] int32 env step at which each query was answered (-1: not yet)
    demos: Trajectory  # the demo pool (the simulated demonstrator's knowledge)


class Early(Method):
    name = "early"
    baseline = True
    Hparams = EarlyHparams
    LEARNERS = {"awac": awac, "sac": sac}  # ``early.learner``: AWAC, or EARLY's own SAC-v1

    def __init__(self, cfg: Config, env):
        self.cfg, self.env = cfg, env
        self.demonstrator = demonstrators.make(cfg, env, demo_pool.closest_start)

    @classmethod
    def config_keys(cls, cfg: Config) -> tuple[str, ...]:
        return ("early", "curriculum.demo_budget", *demonstrators.config_keys(cfg),
                *cls.LEARNERS[cfg.early.learner].KEYS)

    def learner(self, cfg: Config | None = None) -> Learner:
        cfg = self.cfg if cfg is None else cfg
        return self.LEARNERS[cfg.early.learner].learner(cfg)

    def hparams(self, cfg: Config | None = None) -> EarlyHparams:
        return config_keys.from_config(EarlyHparams, self.cfg if cfg is None else cfg)

    def max_demos(self) -> int:
        return 1 + self.cfg.curriculum.demo_budget  # the initial demo and every queried one

    def init(self, key: jax.Array, pool: Trajectory) -> tuple[EarlyState, Trajectory]:
        """An empty uncertainty pool; D gets the pool demo starting closest to the line's centre."""
        del key
        size = self.env.start_size
        trace_starts, trace_steps = queries.empty_trace(self.cfg.curriculum.demo_budget, size)
        state = EarlyState(
            uncertainty=UncertaintyPool.create(self.cfg.early.pool_size, size), n_queried=jnp.zeros((), jnp.int32),
            query_starts=trace_starts, query_env_steps=trace_steps, demos=pool,
        )
        first = demo_pool.closest_start(pool, self.env.start_line(jnp.zeros(())))
        return state, jax.tree.map(lambda x: x[None], first)

    def artifacts(self, state, out_dir) -> dict:
        s = jax.device_get(state.strategy)
        return {"queries": queries.as_list(s.query_starts, s.query_env_steps)}

    def iteration(self, steps, state, hp):
        h, n_eps = hp.method, self.cfg.train.episodes_per_iteration
        key, k_starts, k_u, k_demo = jax.random.split(state.key, 4)
        starts = jax.vmap(self.env.sample_start)(jax.random.split(k_starts, n_eps))
        state, metrics, traj = steps.train_episodes(state.replace(key=key), starts, hp)
        u = jax.vmap(lambda t, k: episode_uncertainty(state.learner, t, k, hp.learner, steps.learner))(
            traj, jax.random.split(k_u, n_eps))
        s: EarlyState = state.strategy

        def one_episode(carry, xs):
            pool, n_wanted = carry
            u_i, start = xs
            thr = jnp.where(pool.full, threshold(pool, h.rho), jnp.nan)
            pool, want, q_start = decide(pool, u_i, start, h.rho, s.n_queried + n_wanted, h.demo_budget)
            return (pool, n_wanted + want.astype(jnp.int32)), (want, q_start, thr)

        (pool, _), (want, q_starts, thr) = jax.lax.scan(one_episode,
                                                        (s.uncertainty, jnp.zeros((), jnp.int32)), (u, starts))
        metrics.update(uncertainty=jnp.mean(u), uncertainty_max=jnp.max(u), threshold=thr[-1])
        state = state.replace(strategy=s.replace(uncertainty=pool))
        if not self.demonstrator.in_graph:  # answered on the host (clfd_jax.human.live)
            metrics.update(queried=jnp.zeros((), jnp.int32), n_queried=s.n_queried, demo_steps=jnp.zeros((), jnp.int32),
                           human_query=want, human_query_start=q_starts)
            return state, metrics
        demos = jax.vmap(lambda q, k: self.demonstrator(s.demos, q, k))(q_starts, jax.random.split(k_demo, n_eps))
        return self.answer_queries(steps, state, q_starts, demos, want, hp, metrics)

    def answer_queries(self, steps, state, q_starts, demos: Trajectory, want, hp, metrics):
        """Applies the demos [n] answering the queries at ``q_starts`` [n] where ``want``: the
        successful ones go to D and the trace, their steps count and are trained on (the in-graph
        demonstrators call it inside ``iteration``, a person's answers come through it from the host)."""
        s: EarlyState = state.strategy
        accept = want & demos.success
        demo_buffer = buffers.add_trajectories(state.demo_buffer, demos.replace(valid=demos.valid & accept[:, None]))
        lengths = jnp.where(accept, demos.length, 0).astype(jnp.int32)
        answered_at = state.env_steps + jnp.cumsum(lengths) - lengths
        trace = queries.record(s.query_starts, s.query_env_steps, s.n_queried, q_starts, accept, answered_at)
        s = s.replace(
            n_queried=s.n_queried + jnp.sum(accept).astype(jnp.int32),
            query_starts=trace[0], query_env_steps=trace[1],
        )
        n_demo_steps = jnp.sum(lengths)
        state = state.replace(strategy=s, demo_buffer=demo_buffer, env_steps=state.env_steps + n_demo_steps)
        state, metrics = steps.extra_updates(state, n_demo_steps * self.cfg.learner.utd, hp, metrics)
        metrics.update(queried=jnp.sum(accept).astype(jnp.int32), n_queried=s.n_queried, demo_steps=n_demo_steps)
        return state, metrics
