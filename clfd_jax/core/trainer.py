"""A run's program pieces, built once: the env, the method, its learner, one iteration and the
evaluation protocol, each jitted.

The Trainer composes what lies below it: the method (``clfd_jax.methods``) decides where episodes
start and which demos enter D; the roll-outs, updates and step accounting every method shares are
``methods.steps.Steps``, which the Trainer builds for the run and hands to ``Method.iteration``;
the learner is the method's ``learner()`` (AWAC for awac and clfd, DDPGfD-BC for ddpgfd_bc, AWAC or
SAC-v1 for EARLY). ``evaluate`` is the evaluation protocol: ``run.eval_episodes`` starts evenly
spaced on the task's start line, deterministic policy, its steps counted in ``eval_env_steps``.
"""

from __future__ import annotations

import copy

import jax
import jax.numpy as jnp

import envs
from clfd_jax import methods
from clfd_jax.agents import Learner, buffers
from clfd_jax.core.grid import program_key
from clfd_jax.methods.steps import Hparams, Steps, TrainState
from clfd_jax.schema import Config
from envs.trajectory import Trajectory


class Trainer:
    """Builds a run's env, method and jitted functions once; every function is pure."""

    def __init__(self, cfg: Config):
        self.cfg = cfg
        self.env = envs.make(cfg.env.task, physics=cfg.env.physics)
        self.method = methods.make(cfg, self.env)
        self.learner: Learner = self.method.learner()
        self.steps = Steps(cfg, self.env, self.learner)
        self.hp = self.hparams_for(cfg)
        self.iteration = jax.jit(self.iteration_fn)
        self.evaluate = jax.jit(self.evaluate_fn)
        self._offline_phase = jax.jit(self.steps.offline_updates)

    def hparams_for(self, cfg: Config) -> Hparams:
        """The traced hyperparameters of ``cfg`` (a config that differs from the trainer's
        only in traced knobs, e.g. a sweep point), for the same compiled functions."""
        return Hparams(learner=self.method.learner(cfg).hparams, method=self.method.hparams(cfg))

    def for_config(self, cfg: Config) -> "Trainer":
        """This trainer (its compiled functions) for ``cfg``, or a new one when ``cfg`` needs
        another program (``grid.program_key`` differs); traced knobs just change ``hp``."""
        if program_key(cfg) != program_key(self.cfg):
            return Trainer(cfg)
        same = copy.copy(self)
        same.cfg, same.hp = cfg, self.hparams_for(cfg)
        return same

    def init(self, key: jax.Array, pool: Trajectory, hp: Hparams | None = None) -> TrainState:
        """Fresh learner and buffers; the method picks its demos from the demo ``pool``; a
        learner's offline phase runs with ``hp`` (default: this trainer's)."""
        L, env = self.cfg.learner, self.env
        k_learner, k_method, key = jax.random.split(key, 3)
        learner = self.learner.init(k_learner, env.observation_size, env.action_size)
        strategy, demos = self.method.init(k_method, pool)
        # Static capacity (a run can be vmapped): every step of every demo the method may add.
        demo_buffer = buffers.ReplayBuffer.create(self.method.max_demos() * env.spec.horizon, env.observation_size)
        demo_buffer = buffers.add_trajectories(demo_buffer, demos)
        rollout_buffer = buffers.ReplayBuffer.create(L.buffer_capacity, env.observation_size)
        if self.learner.offline_updates:  # an offline phase on D alone: it simulates nothing, no env step counts
            learner = self._offline_phase(learner, demo_buffer, rollout_buffer, jax.random.fold_in(k_learner, 1),
                                          self.hp if hp is None else hp)
        zero = jnp.zeros((), jnp.int32)
        return TrainState(learner, demo_buffer, rollout_buffer, strategy, key, zero, zero, zero,
                          jnp.ones((), jnp.bool_))

    def iteration_fn(self, state: TrainState, hp: Hparams) -> tuple[TrainState, dict[str, jax.Array]]:
        """One iteration of the method, not jitted (``iteration`` is its jit; a whole run traces it in its loop)."""
        state, metrics = self.method.iteration(self.steps, state, hp)
        metrics["env_steps"] = state.env_steps
        return state, metrics

    def eval_starts(self) -> jax.Array:
        """``run.eval_episodes`` starts evenly spaced on the task's start line."""
        w = self.env.spec.start_half_width
        return jax.vmap(self.env.start_line)(jnp.linspace(-w, w, self.cfg.run.eval_episodes))

    def evaluate_fn(self, state: TrainState) -> tuple[TrainState, dict[str, jax.Array]]:
        """The evaluation protocol, not jitted (``evaluate`` is its jit)."""
        # Its own key, not drawn from the run's: evaluating (or not, or twice) never changes training.
        k = jax.random.fold_in(state.key, 0x5EED)
        traj = self.steps.rollouts(state.learner, self.eval_starts(), k, deterministic=True)
        metrics = {"success_rate": jnp.mean(traj.success), "eval_length": jnp.mean(traj.length)}
        return state.replace(eval_env_steps=state.eval_env_steps + jnp.sum(traj.length)), metrics
