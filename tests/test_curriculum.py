"""The rules of Algorithm 1 (clfd_jax.methods.curriculum), each pinned on small hand-made cases."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

import envs
from clfd_jax.config import load_config, paper_setting
from clfd_jax.methods import curriculum as C
from clfd_jax.methods.clfd import CLfD
from envs.push import BEHIND_GAP
from envs.trajectory import Trajectory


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


@pytest.mark.parametrize("stage, delta, length, expected",
                         [(1, 10, 14, 11), (11, 10, 14, 14), (14, 10, 14, 14), (1, 100, 5, 5)])
def test_stage_update_never_passes_the_base_demo_start(stage, delta, length, expected):
    assert int(C.advance(jnp.int32(stage), jnp.int32(delta), jnp.int32(length))) == expected


def test_base_state_indexes_from_the_end():
    states = jnp.arange(6, dtype=jnp.float32)[:, None] * jnp.ones((1, 3))  # T_b = 5: states 0..5
    assert float(C.base_state(states, jnp.int32(5), jnp.int32(1))[0]) == 4.0  # g = 1: s[T_b - 1]
    assert float(C.base_state(states, jnp.int32(5), jnp.int32(5))[0]) == 0.0  # g = T_b: the demo's start


@pytest.fixture(scope="module")
def reach():
    # ReachWithObstacleV0's geometry and start rules on the point hand: these rules never step an
    # env, and the point env is built without loading an MJX system
    return envs.make("PointReachV0")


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


def test_push_disk_offset_moves_the_hand_with_the_cube(push):
    centre = jnp.array([0.0, 0.0, 0.02, -0.05, 0.0, 0.05])
    starts = C.sample_disk(push, jax.random.PRNGKey(2), centre, 0.05, 32, push_hand="offset")
    np.testing.assert_allclose(np.asarray(starts[:, 3:5] - starts[:, :2]), [[-0.05, 0.0]] * 32, atol=1e-6)
    assert bool(jnp.all(jax.vmap(push.is_valid_start)(starts)))


def test_push_disk_centre_keeps_a_start_hand_and_replaces_a_pushing_one(push):
    """``push_hand="centre"``: around a rho_0 start (hand at the neutral pose, far from the cube)
    every disk start keeps the centre's hand offset, so the curriculum's last stage starts as the
    evaluation does; around a pushing-contact centre every start has the hand behind its cube."""
    start = push.start_line(jnp.float32(0.05))
    key = jax.random.PRNGKey(3)
    kept = C.sample_disk(push, key, start, 0.05, 32, push_hand="centre")
    np.testing.assert_array_equal(np.asarray(kept),
                                  np.asarray(C.sample_disk(push, key, start, 0.05, 32, push_hand="offset")))
    np.testing.assert_allclose(np.asarray(kept[:, 3:6] - kept[:, :3]),
                               np.broadcast_to(np.asarray(start[3:6] - start[:3]), (32, 3)), atol=1e-6)
    cube = jnp.array([-0.02, 0.12])
    away = (cube - jnp.asarray(push.spec.goal[:2])) / jnp.linalg.norm(cube - jnp.asarray(push.spec.goal[:2]))
    contact = jnp.concatenate([cube, jnp.array([0.02]), cube + 0.028 * away, jnp.array([0.05])])
    replaced = C.sample_disk(push, key, contact, 0.05, 32, push_hand="centre")
    np.testing.assert_array_equal(np.asarray(replaced),
                                  np.asarray(C.sample_disk(push, key, contact, 0.05, 32, push_hand="behind")))
    assert bool(jnp.all(jax.vmap(push.is_valid_start)(replaced)))
    with pytest.raises(ValueError, match="push_hand"):
        C.sample_disk(push, key, start, 0.05, 4, push_hand="above")


def test_push_disk_behind_around_a_pushing_contact_centre(push):
    """A pushing-contact centre (hand touching the cube behind it, cube tilted up by 1.5 mm, hand
    sagging below ee_low, as in oracle push demos) is no valid start, nor is any disk start that
    keeps its hand offset; with the hand behind each sampled cube, the starts are valid and spread
    like a uniform disk sample."""
    goal, radius, n = np.asarray(push.spec.goal[:2]), 0.05, 400
    cube = np.array([-0.02, 0.12])
    away = (cube - goal) / np.linalg.norm(cube - goal)
    centre = jnp.array([*cube, 0.0215, *(cube + 0.028 * away), 0.0148], jnp.float32)

    @jax.jit
    def sample(key):
        valid = jax.vmap(push.is_valid_start)
        behind = C.sample_disk(push, key, centre, radius, n)
        out = behind[:, :2] - goal
        out /= jnp.linalg.norm(out, axis=1, keepdims=True)
        closer = behind.at[:, 3:5].add(-(BEHIND_GAP + 1e-3) * out)  # the hand 1 mm inside the clearance
        offset = C.sample_disk(push, key, centre, radius, n, push_hand="offset")
        return push.is_valid_start(centre), behind, valid(behind), valid(closer), offset, valid(offset)

    centre_ok, behind, behind_ok, closer_ok, offset, offset_ok = map(np.asarray, sample(jax.random.PRNGKey(5)))
    assert not centre_ok and not offset_ok.any()
    np.testing.assert_array_equal(offset, np.broadcast_to(centre, offset.shape))  # a wholly invalid disk: the centre
    assert behind_ok.mean() >= 0.95
    rel = behind[:, :2] - np.asarray(centre[:2])
    r2, angle = (rel**2).sum(1) / radius**2, np.arctan2(rel[:, 1], rel[:, 0])
    assert abs(r2.mean() - 0.5) < 0.05  # E|x - c|^2 = R^2 / 2 for a uniform disk
    assert stats.kstest(r2, "uniform").pvalue > 0.01
    assert stats.kstest(angle, "uniform", args=(-np.pi, 2 * np.pi)).pvalue > 0.01
    # the cube on the table, the hand just clear of it behind it (away from the goal, on the goal-cube
    # line), at the centre's height
    np.testing.assert_allclose(behind[:, 2], push.spec.cube_half)
    hand, out = behind[:, 3:5] - behind[:, :2], behind[:, :2] - goal
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    along, lateral = (hand * out).sum(1), hand[:, 0] * out[:, 1] - hand[:, 1] * out[:, 0]
    assert along.min() > 0.04 and along.max() < 0.08 and np.abs(lateral).max() < 1e-6
    assert not closer_ok.any()
    np.testing.assert_allclose(behind[:, 5], push.spec.ee_low[2])  # 0.0148 clipped into the hand's box


def test_uniform_arc_is_uniform_over_its_valid_part(reach):
    """The default rule: query starts uniform over the valid part of the whole goal-centred arc
    (here the workspace cuts it), against the valid set computed on a fine grid of angles."""
    goal = np.asarray(reach.spec.goal[:2])
    reference = jnp.array([0.15, 0.0, 0.02])
    radius = float(np.linalg.norm(np.asarray(reference[:2]) - goal))
    grid = jnp.linspace(-jnp.pi, jnp.pi, 7200, endpoint=False)

    @jax.jit
    def sample(keys):
        starts, ok = jax.vmap(lambda k: C.sample_arc(reach, k, reference, C.ARC_SAMPLES["uniform"]))(keys)

        def on_circle(a):
            return jnp.concatenate([goal + radius * jnp.array([jnp.cos(a), jnp.sin(a)]), reference[2:]])

        on_grid = jax.vmap(lambda a: C._valid(reach, on_circle(a)))(grid)
        return starts, ok, jax.vmap(lambda s: C._valid(reach, s))(starts), on_grid

    starts, ok, valid, on_grid = map(np.asarray, sample(jax.random.split(jax.random.PRNGKey(6), 400)))
    assert ok.all() and valid.all()
    rel = starts[:, :2] - goal
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), radius, atol=1e-5)
    angle = np.arctan2(rel[:, 1], rel[:, 0])
    assert 0.2 < on_grid.mean() < 0.5  # the workspace leaves about a third of the circle
    valid_cdf = np.cumsum(on_grid) / on_grid.sum()
    assert stats.kstest(angle, lambda a: np.interp(a, np.asarray(grid), valid_cdf)).pvalue > 0.01


def test_farthest_arc_radius_equals_the_stage_difficulty_and_samples_are_valid(reach):
    goal = np.asarray(reach.spec.goal[:2])
    reference = jnp.array([0.15, 0.0, 0.02])
    starts, ok = jax.jit(jax.vmap(lambda k: C.sample_arc(reach, k, reference, 10, rule="farthest")))(
        jax.random.split(jax.random.PRNGKey(3), 50))
    assert bool(jnp.all(ok))
    radius = np.linalg.norm(np.asarray(reference[:2]) - goal)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(starts[:, :2]) - goal, axis=1), radius, atol=1e-5)
    assert bool(jnp.all(jax.vmap(reach.is_valid_start)(starts)))
    # within +-90 degrees of the goal-to-reference direction (+x here): never behind the goal
    assert np.all(np.asarray(starts[:, 0]) >= goal[0] - 1e-6)
    # the farthest of 10 proposals: typically far from the reference
    assert np.median(np.linalg.norm(np.asarray(starts[:, :2] - reference[:2]), axis=1)) > 0.2
    # the prototype's rule, value for value (to float32 rounding: sin and cos may round differently
    # on another processor)
    np.testing.assert_allclose(np.asarray(starts[:3, :2]), np.array(
        [[0.040684767067432404, 0.23160165548324585], [0.05370279774069786, -0.22023889422416687],
         [0.06690114736557007, 0.20725323259830475]], np.float32), rtol=0, atol=1e-6)


def test_arc_rotates_the_push_hand_offset(push):
    goal = np.asarray(push.spec.goal[:2])
    reference = jnp.array([-0.15, 0.0, 0.02, -0.2, 0.0, 0.05])  # hand 5 cm behind the cube, away from the goal
    start, ok = C.sample_arc(push, jax.random.PRNGKey(4), reference, 10, push_hand="offset")
    assert bool(ok)
    cube, hand = np.asarray(start[:2]), np.asarray(start[3:5])
    away = (cube - goal) / np.linalg.norm(cube - goal)
    np.testing.assert_allclose(hand - cube, 0.05 * away, atol=1e-5)  # still behind the cube


def test_arc_query_from_a_pushing_contact_state_finds_a_valid_start_behind_the_cube(push):
    """A reference whose hand touches the cube (a pushing state of a demo) has no valid start on
    its arc with the offset turned along; with the hand placed behind, every key finds one."""
    goal = np.asarray(push.spec.goal[:2])
    reference = jnp.array([-0.15, 0.0, 0.02, -0.172, 0.0, 0.02])  # fingers on the cube's far face
    assert not bool(push.is_valid_start(reference))
    keys = jax.random.split(jax.random.PRNGKey(5), 32)
    arc = jax.jit(jax.vmap(lambda k, rule: C.sample_arc(push, k, reference, C.ARC_SAMPLES["uniform"], push_hand=rule),
                           in_axes=(0, None)), static_argnums=1)
    _, ok_offset = arc(keys, "offset")
    starts, ok = arc(keys, "behind")
    assert not np.any(np.asarray(ok_offset)) and np.all(np.asarray(ok))
    assert np.all(np.asarray(jax.vmap(push.is_valid_start)(starts)))
    cube, hand = np.asarray(starts[:, :2]), np.asarray(starts[:, 3:5])
    away = (cube - goal) / np.linalg.norm(cube - goal, axis=1, keepdims=True)
    assert np.all(np.sum((hand - cube) * away, axis=1) > 0.03)  # behind the cube, away from the goal
    radius = np.linalg.norm(np.asarray(reference[:2]) - goal)
    np.testing.assert_allclose(np.linalg.norm(cube - goal, axis=1), radius, atol=1e-5)  # same difficulty


@pytest.mark.parametrize("base_start", ["random", "centre"])
def test_base_demo_starts_from_rho0_or_the_start_line_centre(reach, base_start):
    """The base demo from a pool (demonstrator=pool) of straight demos from 61 evenly spaced
    start-line points: ``random`` starts it at the pool state closest to a rho_0 start,
    ``centre`` at the start line's centre for every key."""
    spec, horizon, length = reach.spec, reach.spec.horizon, 10
    y0 = np.linspace(-spec.start_half_width, spec.start_half_width, 61, dtype=np.float32)
    first = np.stack([np.full(61, spec.start_x), y0, np.full(61, spec.start_z)], 1).astype(np.float32)
    along = np.minimum(np.arange(horizon + 1) / length, 1.0)[None, :, None]
    states = first[:, None] + along * (np.asarray(spec.goal, np.float32) - first)[:, None]

    def zeros(*shape):
        return jnp.zeros((61, *shape), jnp.float32)

    pool = Trajectory(obs=zeros(horizon, reach.observation_size), action=zeros(horizon, 3), reward=zeros(horizon),
                      next_obs=zeros(horizon, reach.observation_size), done=zeros(horizon),
                      valid=jnp.asarray(np.arange(horizon) < length)[None].repeat(61, 0), states=jnp.asarray(states),
                      length=jnp.full((61,), length, jnp.int32), success=jnp.ones((61,), bool))
    clfd = CLfD(load_config(None, [*paper_setting("reach_v0", "clfd"), f"curriculum.base_start={base_start}"]), reach)
    y = np.array([float(clfd.init(jax.random.PRNGKey(seed), pool)[0].base_states[0, 1]) for seed in range(30)])
    if base_start == "centre":
        np.testing.assert_array_equal(y, 0.0)
    else:  # uniform over the start line, up to the pool's 5 mm spacing
        assert len(np.unique(y)) > 15
        assert stats.kstest(y, "uniform", args=(-spec.start_half_width, 2 * spec.start_half_width)).pvalue > 0.01


def test_score_at_w_edge_puts_q_equal_w_at_the_edge():
    """The authors' code scores 0 < q <= w as 3; Algorithm 1 scores q >= w as mastered (1)."""
    w = jnp.float32(0.7)
    assert int(C.reachability_score(jnp.float32(0.7), w)) == 1
    assert int(C.reachability_score(jnp.float32(0.7), w, edge_at_w=True)) == 3
    assert int(C.reachability_score(jnp.float32(0.8), w, edge_at_w=True)) == 1
    assert int(C.reachability_score(jnp.float32(0.0), w, edge_at_w=True)) == 2


def test_add_candidate_clears_the_slot_width_and_its_kept_starts():
    c = C.Candidates.create(2, 3, n_eval=4)
    c = c.replace(width=jnp.array([0.1, 0.1]), has_starts=jnp.array([True, True]))
    c = C.add_candidate(c, jnp.ones(3), C.ORIGIN_BASE)
    assert np.asarray(c.has_starts).tolist() == [False, True]
    assert np.asarray(c.width).tolist() == pytest.approx([0.0, 0.1])
    assert c.starts.shape == (2, 4, 3)


def test_radius_draw_bunches_starts_near_the_centre(fns):
    """r ~ U(0, R) (the authors' code) puts a quarter of the starts within R/4 of the centre;
    uniform over the area puts 1/16 there."""
    reach = fns("ReachWithObstacleV0").env
    centre = jnp.array([0.15, 0.12, 0.02])  # far from the obstacle: every proposal is valid
    key = jax.random.PRNGKey(3)
    near = {}
    for draw in C.DISK_DRAWS:
        starts = np.asarray(C.sample_disk(reach, key, centre, 0.08, 512, draw=draw))
        near[draw] = float(np.mean(np.linalg.norm(starts[:, :2] - np.asarray(centre[:2]), axis=1) < 0.02))
    assert near["area"] == pytest.approx(1 / 16, abs=0.03)
    assert near["radius"] == pytest.approx(1 / 4, abs=0.06)


def test_a_start_line_candidate_samples_its_segment_of_the_start_line(fns):
    reach = fns("ReachWithObstacleV0").env
    centre = reach.start_line(jnp.float32(0.12))
    c = C.add_candidate(C.Candidates.create(2, 3), centre, C.ORIGIN_LINE)
    c = c.replace(width=c.width.at[0].set(0.05))
    starts = np.asarray(C.sample_candidate(reach, jax.random.PRNGKey(0), c, jnp.int32(0), 0.1, 64,
                                           "centre", "area", True))
    half = reach.spec.start_half_width
    assert np.allclose(starts[:, 0], reach.spec.start_x) and np.allclose(starts[:, 2], reach.spec.start_z)
    assert starts[:, 1].min() >= 0.07 - 1e-6 and starts[:, 1].max() <= half + 1e-6  # clipped to the line's end
