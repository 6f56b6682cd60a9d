"""A whole training run as one compiled program: ``lax.scan`` over evaluation points.

For each point of the fixed grid (0, eval_every, ..., total_env_steps) the program iterates the
method in a ``lax.while_loop`` until ``env_steps`` reaches the point, runs the evaluation protocol
and records a fixed-size row. The schedule is the host runner's (the first iteration boundary at
or past each multiple of ``eval_every``, stopping at the first past ``total_env_steps``), so it
makes exactly the host loop's iterations; points one iteration jumps over repeat its evaluation.
Traced knobs and fixed shapes let ``jax.vmap(segment)`` run a grid of runs as one program
(``running.sweep``), and segments over slices of the points let the host checkpoint between them.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from clfd_jax.core.trainer import Trainer
from clfd_jax.methods.steps import Hparams, TrainState


def eval_points(total_env_steps: int, eval_every: int) -> np.ndarray:
    """The env-step grid [P] of a run's evaluation points: 0, every, 2 every, ..., total."""
    n = math.ceil(total_env_steps / eval_every)
    return np.minimum(np.arange(n + 1) * eval_every, total_env_steps).astype(np.int32)


class WholeRun:
    """``segment(state, hp, targets) -> (state, rows)``: the pure program of a run's slice.

    ``rows`` is a dict of arrays [S, ...] (S = len(targets)): ``env_steps`` reached,
    ``success_rate`` and ``eval_length`` of the evaluation there, and ``iter/<name>`` for each
    metric of the last iteration before it (before the first iteration: zeros, with ``finite`` 1 and
    ``first_nonfinite_update`` -1, as for an iteration without updates)."""

    def __init__(self, trainer: Trainer):
        self.trainer = trainer

    def _zero_iteration_metrics(self, state: TrainState, hp: Hparams) -> dict[str, jax.Array]:
        shapes = jax.eval_shape(self.trainer.iteration_fn, state, hp)[1]
        zeros = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)
        return {**zeros, **self.trainer.steps.no_updates()}

    def segment(self, state: TrainState, hp: Hparams, targets: jax.Array) -> tuple[TrainState, dict]:
        trainer = self.trainer

        def to_point(carry, target):
            def not_there(c):
                return c[0].env_steps < target

            def iterate(c):  # under vmap every run executes this; the ones already there only speculatively
                return trainer.iteration_fn(c[0].replace(live=not_there(c)), hp)

            state, last = jax.lax.while_loop(not_there, iterate, carry)
            state, evaluation = trainer.evaluate_fn(state)
            row = {"env_steps": state.env_steps, "eval_env_steps": state.eval_env_steps, **evaluation,
                   **{f"iter/{k}": v for k, v in last.items()}}
            return (state, last), row

        carry = (state, self._zero_iteration_metrics(state, hp))
        (state, _), rows = jax.lax.scan(to_point, carry, targets)
        return state, rows

    def run(self, state: TrainState, hp: Hparams, total_env_steps: int, eval_every: int) -> tuple[TrainState, dict]:
        """The whole run from ``state`` (``Trainer.init``) in one scan: (final state, rows [P])."""
        targets = jnp.asarray(eval_points(total_env_steps, eval_every))
        return self.segment(state, hp, targets)


def dedupe_evaluations(rows: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """One run's rows with the repeated evaluations (points an iteration jumped over) dropped:
    the evaluations the host runner writes to ``metrics.jsonl``."""
    steps = np.asarray(rows["env_steps"])
    keep = np.concatenate([[True], steps[1:] != steps[:-1]])
    return {k: np.asarray(v)[keep] for k, v in rows.items()}
