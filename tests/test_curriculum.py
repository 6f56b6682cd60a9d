"""The rules of Algorithm 1 (clfd_jax.curriculum), each pinned on small hand-made cases."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from clfd_jax import curriculum as C


@pytest.mark.parametrize(
    "q, w, score",
    [(0.0, 0.7, 2), (0.1, 0.7, 3), (0.69, 0.7, 3), (0.7, 0.7, 1), (1.0, 0.7, 1), (0.5, 0.5, 1), (0.49, 0.5, 3)],
)
def test_reachability_score_at_the_boundaries(q, w, score):
    assert int(C.reachability_score(jnp.float32(q), jnp.float32(w))) == score


def test_select_is_uniform_among_the_best_active():
    score = jnp.array([3, 1, 3, 2, 3, 3], jnp.int32)
    active = jnp.array([True, True, True, True, True, False])  # slot 5 scores 3 but is inactive
    picks = np.asarray(jax.vmap(lambda k: C.select(k, score, active))(jax.random.split(jax.random.PRNGKey(0), 6000)))
    counts = np.bincount(picks, minlength=6)
    assert counts[[1, 3, 5]].sum() == 0
    np.testing.assert_allclose(counts[[0, 2, 4]] / 6000, 1 / 3, atol=0.03)


def test_add_candidate_fills_free_slots_and_counts_overflow():
    c = C.Candidates.create(2, 3)
    c = C.add_candidate(c, jnp.ones(3), C.ORIGIN_BASE)
    c = C.add_candidate(c, 2 * jnp.ones(3), C.ORIGIN_QUERY, when=jnp.array(False))  # not added
    c = C.add_candidate(c, 3 * jnp.ones(3), C.ORIGIN_QUERY)
    assert np.asarray(c.active).tolist() == [True, True]
    assert np.asarray(c.origin).tolist() == [C.ORIGIN_BASE, C.ORIGIN_QUERY]
    np.testing.assert_array_equal(np.asarray(c.centre[:, 0]), [1, 3])
    c = C.add_candidate(c, 4 * jnp.ones(3), C.ORIGIN_QUERY)  # full
    assert int(c.dropped) == 1 and np.asarray(c.centre[:, 0]).tolist() == [1, 3]
    c = c.replace(active=jnp.array([False, True]))  # removal frees a slot for reuse
    c = C.add_candidate(c, 5 * jnp.ones(3), C.ORIGIN_BASE)
    np.testing.assert_array_equal(np.asarray(c.centre[:, 0]), [5, 3])


@pytest.mark.parametrize("stage, delta, length, expected", [(1, 10, 14, 11), (11, 10, 14, 14), (14, 10, 14, 14), (1, 100, 5, 5)])
def test_stage_update_never_passes_the_base_demo_start(stage, delta, length, expected):
    assert int(C.advance(jnp.int32(stage), jnp.int32(delta), jnp.int32(length))) == expected


def test_base_state_indexes_from_the_end():
    states = jnp.arange(6, dtype=jnp.float32)[:, None] * jnp.ones((1, 3))  # T_b = 5: states 0..5
    assert float(C.base_state(states, jnp.int32(5), jnp.int32(1))[0]) == 4.0  # g = 1: s[T_b - 1]
    assert float(C.base_state(states, jnp.int32(5), jnp.int32(5))[0]) == 0.0  # g = T_b: the demo's start


@pytest.fixture(scope="module")
def reach():
    return envs.make("ReachWithObstacleV0")


@pytest.fixture(scope="module")
def push():
    return envs.make("PushWithObstacleV0")


def test_disk_samples_are_valid_and_inside_the_radius(reach):
    centre = jnp.array([0.15, 0.05, 0.02])
    starts = jax.jit(lambda k: C.sample_disk(reach, k, centre, 0.1, 64))(jax.random.PRNGKey(1))
    d = np.linalg.norm(np.asarray(starts[:, :2] - centre[:2]), axis=1)
    assert d.max() <= 0.1 + 1e-6 and d.std() > 0.01
    assert bool(jnp.all(jax.vmap(reach.is_valid_start)(starts)))
    np.testing.assert_allclose(np.asarray(starts[:, 2]), 0.02)


def test_push_disk_moves_the_hand_with_the_cube(push):
    centre = jnp.array([0.0, 0.0, 0.02, -0.05, 0.0, 0.05])
    starts = C.sample_disk(push, jax.random.PRNGKey(2), centre, 0.05, 32)
    np.testing.assert_allclose(np.asarray(starts[:, 3:5] - starts[:, :2]), [[-0.05, 0.0]] * 32, atol=1e-6)
    assert bool(jnp.all(jax.vmap(push.is_valid_start)(starts)))


def test_arc_radius_equals_the_stage_difficulty_and_samples_are_valid(reach):
    goal = np.asarray(reach.spec.goal[:2])
    reference = jnp.array([0.15, 0.0, 0.02])
    starts, ok = jax.jit(jax.vmap(lambda k: C.sample_arc(reach, k, reference, 10)))(jax.random.split(jax.random.PRNGKey(3), 50))
    assert bool(jnp.all(ok))
    radius = np.linalg.norm(np.asarray(reference[:2]) - goal)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(starts[:, :2]) - goal, axis=1), radius, atol=1e-5)
    assert bool(jnp.all(jax.vmap(reach.is_valid_start)(starts)))
    # within +-90 degrees of the goal-to-reference direction (+x here): never behind the goal
    assert np.all(np.asarray(starts[:, 0]) >= goal[0] - 1e-6)
    # the farthest of 10 proposals: typically far from the reference
    assert np.median(np.linalg.norm(np.asarray(starts[:, :2] - reference[:2]), axis=1)) > 0.2


def test_arc_rotates_the_push_hand_offset(push):
    goal = np.asarray(push.spec.goal[:2])
    reference = jnp.array([-0.15, 0.0, 0.02, -0.2, 0.0, 0.05])  # hand 5 cm behind the cube, away from the goal
    start, ok = C.sample_arc(push, jax.random.PRNGKey(4), reference, 10)
    assert bool(ok)
    cube, hand = np.asarray(start[:2]), np.asarray(start[3:5])
    away = (cube - goal) / np.linalg.norm(cube - goal)
    np.testing.assert_allclose(hand - cube, 0.05 * away, atol=1e-5)  # still behind the cube
