"""A fixed short run of every method against the values it gave when they were recorded.

A refactoring that should not change behaviour must leave these runs as they were: the
iterations' metrics, the evaluations, the env-step count and the learner's parameters (as two
checksums). The runs are the trainer's own pieces in the host loop's order (``runner.initial_state``,
``Trainer.iteration`` until ``run.total_env_steps``, ``Trainer.evaluate`` before the first and
after the last iteration), each method on its own protocol's learner (AWAC, AWAC without
LayerNorm, SAC-v1, DDPGfD-BC), tiny networks, on ReachWithObstacleV0.

What must be exact is exact: the config, every count (iterations, env steps, episodes, buffer
sizes), every integer and boolean metric. Floats are compared to a relative tolerance, RTOL,
because another processor rounds differently: on an Intel Xeon VM the AWAC run's q_mean came out
2.4e-6 (relative) from the record made on the AMD EPYC development VM, with every other float of
every run within 1e-6. That stayed so with XLA's ISA capped at AVX2, its Eigen threading off and
the compilation cache off, so it is not XLA's vector width or threading alone; the cause was not
found. A deliberately tiny change, the critic learning rate nudged by 1e-3 of itself, moves 13-21
of each run's 34-48 floats by more than RTOL, the largest by 2.5e-3 (EARLY) to 1.7e-2
(DDPGfD-BC). RTOL = 1e-4 sits between the two: 40x above the processors' difference, 25x below
the smallest of the nudge's largest changes (measured on the AMD VM;
``test_a_nudged_learning_rate_is_caught`` repeats the nudge, ``-m slow``). The current record was
made on the Intel Xeon VM.

A change meant to alter behaviour records them again:

    CLFD_RECORD=1 python -m pytest -q -n 0 tests/test_recorded_metrics.py
"""

from __future__ import annotations

import json
import os
import pathlib

import jax
import numpy as np
import pytest

from clfd_jax.config import load_config, paper_setting
from clfd_jax.core.trainer import Trainer
from clfd_jax.running import runner

RECORD = pathlib.Path(__file__).parent / "data" / "recorded_metrics.json"
COMMON = [
    "learner.policy_hidden=[32]", "learner.critic_hidden=[32]", "learner.batch_size=16",
    "learner.buffer_capacity=5000", "demos.pool_size=4", "train.episodes_per_iteration=2",
    "run.total_env_steps=500", "run.eval_episodes=4",
]
OVERRIDES = {  # each method's runs set only keys it reads (a run refuses the others)
    "awac": [*COMMON, "demos.num_offline_demos=2", "learner.offline_updates=20", "learner.offline_batch_size=16"],
    "ddpgfd_bc": [*COMMON, "demos.num_offline_demos=2"],
    "clfd": [*COMMON, "curriculum.n_eval=2", "curriculum.n_train=2", "curriculum.max_candidates=4",
             "curriculum.demo_budget=2", "curriculum.query_every=1"],
    "early": [*COMMON, "curriculum.demo_budget=2", "early.pool_size=2"],
}
RTOL = 1e-4  # see the module docstring for how it was measured


def _plain(tree) -> dict:
    """Scalars as Python numbers, arrays as (nested) lists; NaN as the string 'nan' (JSON)."""
    def one(v):
        a = np.asarray(v)
        if a.dtype == bool:
            return a.tolist()
        if np.issubdtype(a.dtype, np.integer):
            return a.tolist()
        a = a.astype(np.float64)
        return np.where(np.isnan(a), None, a).tolist() if a.ndim else (None if np.isnan(a) else float(a))
    return {k: one(v) for k, v in sorted(jax.device_get(tree).items())}


def checksums(params) -> dict[str, float]:
    """Sum and sum of absolute values of every parameter, in float64."""
    leaves = [np.asarray(x, np.float64) for x in jax.tree.leaves(jax.device_get(params))]
    return {"sum": float(sum(x.sum() for x in leaves)), "abs_sum": float(sum(np.abs(x).sum() for x in leaves))}


def short_run(method: str, overrides: list[str] | None = None) -> dict:
    overrides = OVERRIDES[method] if overrides is None else overrides
    cfg = load_config(None, [*paper_setting("reach_v0", method), *overrides])
    trainer = Trainer(cfg)
    state = runner.initial_state(trainer, cfg)
    state, first_eval = trainer.evaluate(state)
    iterations = []
    while int(state.env_steps) < cfg.run.total_env_steps:
        state, m = trainer.iteration(state, trainer.hp)
        iterations.append(m)
    state, last_eval = trainer.evaluate(state)
    learner = state.learner
    return {
        "overrides": overrides,
        "iterations": len(iterations),
        "env_steps": int(state.env_steps), "eval_env_steps": int(state.eval_env_steps), "episodes": int(state.episodes),
        "demo_buffer_size": int(state.demo_buffer.size), "rollout_buffer_size": int(state.rollout_buffer.size),
        "first_iteration": _plain(iterations[0]), "last_iteration": _plain(iterations[-1]),
        "first_eval": _plain(first_eval), "last_eval": _plain(last_eval),
        "learner_params": checksums({k: v for k, v in vars(learner).items() if k.endswith("params")}),
        "learner_optimiser": checksums({k: v for k, v in vars(learner).items() if k.endswith("opt_state")}),
    }


def _compare(got, want, where: str) -> list[str]:
    if isinstance(want, dict):
        if set(got) != set(want):
            return [f"{where}: keys {sorted(set(got) ^ set(want))} differ"]
        return [d for k in want for d in _compare(got[k], want[k], f"{where}.{k}")]
    if isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            return [f"{where}: {got!r} != {want!r}"]
        return [d for i, (g, w) in enumerate(zip(got, want)) for d in _compare(g, w, f"{where}[{i}]")]
    if isinstance(want, float) and isinstance(got, float) and not isinstance(want, bool):
        return [] if np.isclose(got, want, rtol=RTOL, atol=0.0) else [f"{where}: {got!r} != {want!r}"]
    return [] if got == want else [f"{where}: {got!r} != {want!r}"]


def test_the_tolerance_admits_another_processor_and_refuses_a_nudge():
    """The AWAC run's last q_mean as the AMD VM recorded it, against the Intel VM's (admitted) and
    the nudged run's (refused): the measurements of the module docstring, made before AWAC had its
    offline phase (the record has moved on since)."""
    want = 0.013637950643897057
    assert _compare(0.013637918047606945, want, "intel") == []
    assert _compare(0.01373220793902874, want, "nudged") != []


@pytest.mark.slow
@pytest.mark.parametrize("method", list(OVERRIDES))
def test_a_nudged_learning_rate_is_caught(method):
    """The critic learning rate 1e-3 of itself higher: the comparison must see it."""
    cfg = load_config(None, [*paper_setting("reach_v0", method), *OVERRIDES[method]])
    nudged = [*OVERRIDES[method], f"learner.critic_lr={cfg.learner.critic_lr * 1.001!r}"]
    got = json.loads(json.dumps(short_run(method, nudged)))
    want = json.loads(RECORD.read_text())[method]
    diffs = _compare({**got, "overrides": want["overrides"]}, want, method)
    assert len(diffs) >= 5, diffs


@pytest.mark.parametrize("method", list(OVERRIDES))
def test_a_short_run_gives_the_recorded_metrics(method):
    got = json.loads(json.dumps(short_run(method)))  # the form it is stored in
    if os.environ.get("CLFD_RECORD"):
        recorded = json.loads(RECORD.read_text()) if RECORD.exists() else {}
        recorded[method] = got
        RECORD.parent.mkdir(exist_ok=True)
        RECORD.write_text(json.dumps(recorded, indent=1, sort_keys=True) + "\n")
        pytest.skip(f"recorded {method} in {RECORD}")
    want = json.loads(RECORD.read_text())[method]
    assert got["overrides"] == want["overrides"], "the run's config changed: record it again (module docstring)"
    diffs = _compare(got, want, method)
    assert not diffs, "differs from the recorded run:\n" + "\n".join(diffs[:30])
