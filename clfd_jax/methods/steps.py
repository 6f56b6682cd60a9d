"""What every method's iteration runs through, the same for all methods so comparisons are fair.

A method decides where episodes start and what enters the demo buffer; ``Steps``, bound to a
run's env, learner and settings, does the rest: ``rollouts`` (one batched ``run_episodes``),
``train_on`` (roll-outs in batches of ``train.episodes_per_iteration``, their real steps into R,
then as many updates as real steps, times ``learner.utd``, on balanced batches) and
``extra_updates``. The Trainer builds one and hands it to ``Method.iteration``; no method calls
the Trainer. What ``TrainState.env_steps`` counts (and ``eval_env_steps`` apart):
docs/ARCHITECTURE.md, "Env-step accounting".
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
from flax import struct

from clfd_jax.agents import buffers
from envs.rollout import run_episodes
from envs.trajectory import Trajectory

if TYPE_CHECKING:
    from clfd_jax.agents import Learner
    from clfd_jax.schema import Config


@struct.dataclass
class TrainState:
    learner: Any  # the learner's state (e.g. awac.AWACState)
    demo_buffer: buffers.ReplayBuffer
    rollout_buffer: buffers.ReplayBuffer
    strategy: Any  # the method's own state (a pytree; empty for offline-demo methods)
    key: jax.Array
    env_steps: jax.Array  # () int32: every step the method simulated
    eval_env_steps: jax.Array  # () int32: steps of evaluation-protocol roll-outs
    episodes: jax.Array  # () int32: training episodes so far
    # () bool, False while this run's iteration is speculative: in a vmapped sweep a run already at
    # its evaluation point still executes the others' loop body, and its results are discarded
    # (``WholeRun.segment``); then its roll-outs simulate nothing and its update loops run no trip,
    # so it does not stretch the batch's loops to its own (unused) lengths. True outside sweeps.
    live: jax.Array


@struct.dataclass
class Hparams:
    """Every traced hyperparameter of a run: a sweep vmaps over a stack of these."""

    learner: Any  # the learner's traced knobs (e.g. awac.AWACHparams)
    method: Any  # the method's traced knobs (e.g. w, delta_g for clfd); None when it has none


def means(tally: dict[str, jax.Array]) -> dict[str, jax.Array]:
    """Per-update means over the finite updates; ``finite`` the fraction of finite updates (1
    when there was no update)."""
    n, n_ok = tally["updates"], tally["finite"]
    metrics = {k: v / jnp.maximum(n_ok, 1) for k, v in tally.items() if k not in ("updates", "first_nonfinite_update")}
    # Exactly 1 when every update was finite (also with none): on a GPU XLA divides approximately
    # (on an H100, 300 / 300 comes out 0.99999994). Divergence itself is read from the exact
    # integer ``first_nonfinite_update`` (``runner.diverged``), never from this fraction.
    metrics["finite"] = jnp.where(n_ok >= n, 1.0, n_ok / jnp.maximum(n, 1))
    return {**metrics, "updates": n, "first_nonfinite_update": tally["first_nonfinite_update"]}


class Steps:
    """Roll-outs, updates and step accounting of one run's env, learner and settings; every
    function is pure (jittable, vmappable over runs)."""

    def __init__(self, cfg: Config, env, learner: Learner):
        self.cfg, self.env, self.learner = cfg, env, learner
        self.metric_names = tuple(f.name for f in dataclasses.fields(learner.metrics))

    def rollouts(self, learner, starts: jax.Array, key: jax.Array, deterministic: bool,
                 active: jax.Array | None = None) -> Trajectory:
        """One episode per start ([N, start_size]), in one vmapped call; only the ``active`` ones
        [N] are simulated (``run_episodes``)."""

        def policy(carry, env_state, k):
            return self.learner.act(learner, env_state.obs, k, deterministic), carry

        keys = jax.random.split(key, starts.shape[0])
        return run_episodes(self.env, policy, jnp.zeros(()), starts, keys, self.cfg.train.rollout_chunk, active)

    def update_loop(self, learner, demo_buffer, rollout_buffer, n_updates, key, hp, tally, batch_size=None):
        """``n_updates`` (traced) learner updates on balanced batches of ``batch_size`` (static;
        None: ``learner.batch_size``), counted on into ``tally`` (``new_tally``)."""
        L = self.cfg.learner
        batch_size = L.batch_size if batch_size is None else batch_size
        if L.demo_fraction is None:  # uniform over D and R together: D's share of all stored steps
            fraction = demo_buffer.size / jnp.maximum(demo_buffer.size + rollout_buffer.size, 1)
        else:
            fraction = L.demo_fraction

        def body(i, carry):
            learner, t = carry
            k_batch, k_step = jax.random.split(jax.random.fold_in(key, i))
            batch, is_demo = buffers.sample_balanced_tagged(demo_buffer, rollout_buffer, k_batch, batch_size, fraction)
            learner, m = self.learner.update(learner, batch, is_demo, k_step, hp.learner)
            ok = jnp.asarray(m.finite, bool)
            sums = {n: t[n] + jnp.where(ok, jnp.asarray(getattr(m, n), jnp.float32), 0.0) for n in self.metric_names}
            first = t["first_nonfinite_update"]
            first = jnp.where((first < 0) & ~ok, t["updates"], first)
            return learner, {**sums, "updates": t["updates"] + 1, "first_nonfinite_update": first}

        return jax.lax.fori_loop(0, n_updates, body, (learner, tally))

    def offline_updates(self, learner, demo_buffer, rollout_buffer, key, hp):
        """The learner's offline phase (``Learner.offline_updates``): its updates before the first
        roll-out, so on batches of D alone (``sample_balanced`` draws every row from D while R is empty),
        of ``Learner.offline_batch_size`` rows."""
        learner, _ = self.update_loop(learner, demo_buffer, rollout_buffer, self.learner.offline_updates, key, hp,
                                      self.new_tally(), self.learner.offline_batch_size)
        return learner

    def new_tally(self) -> dict[str, jax.Array]:
        """Metric sums over the *finite* updates (``finite``: how many), all updates, and the index
        of the first non-finite one (-1: none): a diverged iteration's means still show the
        magnitudes that led up to the NaN, and where in the iteration it came."""
        sums = {n: jnp.zeros((), jnp.float32) for n in self.metric_names}
        return {**sums, "updates": jnp.zeros((), jnp.int32), "first_nonfinite_update": jnp.full((), -1, jnp.int32)}

    def no_updates(self) -> dict[str, jax.Array]:
        """The update metrics of an iteration without updates."""
        return means(self.new_tally())

    def _tally_of(self, metrics: dict[str, jax.Array]) -> dict[str, jax.Array]:
        """The tally that ``means`` made ``metrics`` from (to count more updates into them)."""
        n = metrics["updates"]
        n_ok = jnp.round(metrics["finite"] * n)
        sums = {k: metrics[k] * n_ok for k in self.metric_names}
        return {**sums, "finite": n_ok, "updates": n, "first_nonfinite_update": metrics["first_nonfinite_update"]}

    def train_on(self, state: TrainState, starts: jax.Array, hp: Hparams) -> tuple[TrainState, dict[str, jax.Array]]:
        """Training episodes from ``starts`` [N, start_size], in batches of
        ``train.episodes_per_iteration`` (N must be a multiple), each batch followed by as many
        updates as its real steps times ``utd``. Metrics: means over its finite updates (``means``)."""
        return self.train_episodes(state, starts, hp)[:2]

    def train_episodes(
        self, state: TrainState, starts: jax.Array, hp: Hparams
    ) -> tuple[TrainState, dict[str, jax.Array], Trajectory]:
        """``train_on``, also returning the episodes it rolled out ([N, T], in ``starts`` order)."""
        batch = self.cfg.train.episodes_per_iteration
        chunks = starts.reshape(-1, batch, starts.shape[-1])

        def chunk(carry, xs):
            learner, rollout_buffer, tally = carry
            chunk_starts, key = xs
            k_roll, k_upd = jax.random.split(key)
            traj = self.rollouts(learner, chunk_starts, k_roll, deterministic=False,
                                 active=jnp.broadcast_to(state.live, chunk_starts.shape[:1]))
            rollout_buffer = buffers.add_trajectories(rollout_buffer, traj)
            n_updates = jnp.sum(traj.length) * self.cfg.learner.utd
            learner, tally = self.update_loop(learner, state.demo_buffer, rollout_buffer, n_updates, k_upd, hp, tally)
            return (learner, rollout_buffer, tally), traj

        key, sub = jax.random.split(state.key)
        init = (state.learner, state.rollout_buffer, self.new_tally())
        (learner, rollout_buffer, tally), traj = jax.lax.scan(chunk, init,
                                                              (chunks, jax.random.split(sub, chunks.shape[0])))
        traj = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), traj)
        n_eps, n_steps = starts.shape[0], jnp.sum(traj.length).astype(jnp.int32)
        metrics = means(tally)
        metrics.update(
            train_steps=n_steps,
            train_success=jnp.mean(traj.success), train_return=jnp.sum(traj.reward) / n_eps,
            train_length=n_steps / n_eps,
        )
        new = state.replace(
            learner=learner, rollout_buffer=rollout_buffer, key=key, env_steps=state.env_steps + n_steps,
            episodes=state.episodes + n_eps,
        )
        return new, metrics, traj

    def extra_updates(
        self, state: TrainState, n_updates: jax.Array, hp: Hparams, metrics: dict[str, jax.Array]
    ) -> tuple[TrainState, dict[str, jax.Array]]:
        """``n_updates`` (traced) more updates after ``train_on`` (e.g. EARLY trains on a queried
        demo's steps), folded into its ``metrics``: means over all finite updates, ``updates`` the total."""
        key, sub = jax.random.split(state.key)
        tally = self._tally_of(metrics)
        n_updates = jnp.where(state.live, n_updates, 0)
        learner, tally = self.update_loop(state.learner, state.demo_buffer, state.rollout_buffer,
                                          n_updates, sub, hp, tally)
        return state.replace(learner=learner, key=key), {**metrics, **means(tally)}
