"""The scripted demonstrator: success rates, determinism, stable pushing, no recompiles."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import envs
from envs import oracle, sampling
from envs.push import PushWithObstacle

N_STARTS = 200
# The target is 98 % everywhere. PushWithObstacleV1, whose detour has the most turns, measures
# 100 % without noise and 98.5 % with the human noise on these 200 starts at the human pace (its
# oracle circles the cube low to a new push direction, TaskSpec.push_orbit; lifting over it, 97 %
# and 92 % on 64 starts): a push along y meets the cube with one finger, and the cube can drift into
# the second bar. Its bound leaves room for the binomial spread (9+ failures at 1.5 % has
# probability ~0.4 %), so that a regression fails.
MIN_SUCCESS = {"PushWithObstacleV1": 0.96}
# The default suite checks 64 starts (the 200-start measurement is `-m slow`, ~4 min); its bounds
# allow the binomial spread of 64 draws at the measured rates (PushV1: 6+ failures at 1.5 % has
# probability ~0.04 %).
N_STARTS_QUICK = 64
MIN_SUCCESS_QUICK = {"PushWithObstacleV1": 0.92, "PushWithObstacleV0": 0.95}


def _check_oracle(fns, name: str, n: int, bound: float) -> None:
    f = fns(name)
    starts, ok = sampling.valid_uniform_starts(f.env, jax.random.PRNGKey(11), n)
    assert bool(ok.all())
    human_noise, speed = oracle.human_like(f.env)
    keys = jax.random.split(jax.random.PRNGKey(12), n)
    compiled_before = None
    for noise in (0.0, human_noise):
        tr = f.demos(starts, keys, noise, speed)
        compiled_before = compiled_before or f.demos._cache_size()
        successes = int(np.sum(tr.success))  # counted, not a float32 mean compared with a double
        assert successes >= round(bound * n), f"{name} noise={noise}: oracle success {successes}/{n}"
        # Padding is zeroed and lengths are consistent with the valid mask.
        np.testing.assert_array_equal(np.asarray(tr.valid).sum(1), np.asarray(tr.length))
        if isinstance(f.env, PushWithObstacle):  # stable pushing: the cube is never launched
            cube_speed = np.linalg.norm(np.asarray(tr.obs[..., 12:15]), axis=-1)
            # The hand tops out near 1 m/s; an unstable contact launched the cube at 2-6 m/s.
            assert cube_speed.max() < 2.0, f"cube reached {cube_speed.max():.2f} m/s"
    assert f.demos._cache_size() == compiled_before  # the second noise level reused the program


# PushWithObstacleV1 under -m slow (suite time on 2 cores): PushWithObstacleV0 checks the Push oracle here.
@pytest.mark.parametrize("name", [n if n != "PushWithObstacleV1" else pytest.param(n, marks=pytest.mark.slow)
                                  for n in envs.names()])
def test_oracle_succeeds_from_random_valid_starts(fns, name):
    _check_oracle(fns, name, N_STARTS_QUICK, MIN_SUCCESS_QUICK.get(name, 0.98))


@pytest.mark.slow
@pytest.mark.parametrize("name", envs.names())
def test_oracle_success_rate_on_200_starts(fns, name):
    _check_oracle(fns, name, N_STARTS, MIN_SUCCESS.get(name, 0.98))


# The next two run batches of N_STARTS_QUICK: the programs the success checks above compiled.
def test_same_key_same_trajectory_and_no_recompile(fns):
    f = fns("ReachWithObstacleV0")
    starts, _ = sampling.valid_uniform_starts(f.env, jax.random.PRNGKey(5), N_STARTS_QUICK)
    keys = jax.random.split(jax.random.PRNGKey(6), N_STARTS_QUICK)
    a = f.demos(starts, keys, 0.2, 0.5)
    b = f.demos(starts, keys, 0.2, 0.5)
    c = f.demos(starts, jax.random.split(jax.random.PRNGKey(7), N_STARTS_QUICK), 0.2, 0.5)
    np.testing.assert_array_equal(np.asarray(a.action), np.asarray(b.action))
    assert not np.array_equal(np.asarray(a.action), np.asarray(c.action))  # the key matters
    before = f.demos._cache_size()
    f.demos(starts + 0.001, keys, 0.1, 0.4)
    assert f.demos._cache_size() == before


def test_noise_makes_demos_differ_but_not_fail(fns):
    """From one start, human-like noise gives different demos that still succeed at the oracle's
    bar (98 %: 63 of these 64)."""
    f = fns("ReachWithObstacleV1")
    start = f.env.start_line(jax.numpy.array(0.0))
    starts = jax.numpy.stack([start] * N_STARTS_QUICK)
    keys = jax.random.split(jax.random.PRNGKey(1), N_STARTS_QUICK)
    tr = f.demos(starts, keys, *oracle.human_like(f.env))
    assert int(np.sum(tr.success)) >= round(0.98 * N_STARTS_QUICK)
    assert len({tuple(np.asarray(x).round(4)) for x in tr.states[:, 3]}) > 1
