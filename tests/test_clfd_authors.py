"""The authors' code's rules where they differ from Algorithm 1 as written
(``configs/variants/clfd_authors.yaml``), each checked at the iteration level on the point hand."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from clfd_jax.config import load_config, paper_setting
from clfd_jax.core.trainer import Trainer
from clfd_jax.methods import curriculum as C
from envs import demo_pool
from conftest import POINT

VARIANT = "configs/variants/clfd_authors.yaml"


@pytest.fixture(scope="module")
def authors(tiny):
    cfg = load_config(VARIANT, tiny("clfd", POINT, "curriculum.demo_budget=3"))
    trainer = Trainer(cfg)
    pool = demo_pool.build(trainer.env, jax.random.PRNGKey(0), size=4)
    return trainer, trainer.init(jax.random.PRNGKey(1), pool)


def _with(trainer, **method_hp):
    m = trainer.hp.method
    return trainer.hp.replace(method=m.replace(**{k: jnp.asarray(v, getattr(m, k).dtype)
                                                  for k, v in method_hp.items()}))


def test_the_variant_sets_every_rule():
    cur = load_config(VARIANT, [POINT]).curriculum
    assert (cur.update_on_eval, cur.base_candidate, cur.fixed_eval_starts, cur.score_at_w, cur.budget_counts_base,
            cur.disk_draw, cur.base_start) == (True, "in_place", True, "edge", True, "radius", "centre")
    default = load_config(None, [*paper_setting("reach_v0", "clfd"), POINT]).curriculum
    assert (default.update_on_eval, default.base_candidate, default.fixed_eval_starts) == (False, "added", False)


def test_every_simulated_step_updates(authors):
    trainer, state = authors
    new, m = trainer.iteration(state, _with(trainer, query_every=1000))
    steps = int(m["eval_steps"]) + int(m["train_steps"]) + int(m["post_steps"])
    assert int(m["eval_steps"]) > 0 and int(m["updates"]) == steps == int(new.env_steps)


def test_a_mastered_base_candidate_moves_in_place_and_is_never_removed(authors):
    trainer, state = authors
    new, m = trainer.iteration(state, _with(trainer, query_every=1000, w=1e-6))  # any success masters it
    cands = new.strategy.candidates
    assert int(jnp.sum(cands.active)) == 1 and not bool(m["removed"])
    if float(m["post_success"]) > 0:
        stage = int(new.strategy.stage)
        assert stage == min(1 + 10, int(state.strategy.base_length))
        np.testing.assert_allclose(cands.centre[0],
                                   C.base_state(new.strategy.base_states, new.strategy.base_length, stage))
        assert not bool(cands.has_starts[0])  # moved: new evaluation starts next time
    new, m = trainer.iteration(state, _with(trainer, query_every=1000, w=1.0))  # post-update success < 1: stays
    if float(m["post_success"]) < 1:
        assert int(new.strategy.stage) == 1 and bool(new.strategy.candidates.has_starts[0])


def test_at_the_base_demos_start_the_candidate_becomes_the_start_line_and_widens(authors):
    trainer, state = authors
    s = state.strategy
    at_start = state.replace(strategy=s.replace(stage=s.base_length))
    hp = _with(trainer, query_every=1000, w=1e-6)
    one, m = trainer.iteration(at_start, hp)
    if float(m["post_success"]) == 0:
        pytest.skip("the tiny policy never succeeded from the base start")
    cands = one.strategy.candidates
    assert int(cands.origin[0]) == C.ORIGIN_LINE and float(cands.width[0]) == pytest.approx(0.05)
    assert float(m["line_width"]) == pytest.approx(0.05)
    two, m = trainer.iteration(one, hp)
    if float(m["post_success"]) > 0:
        assert float(two.strategy.candidates.width[0]) == pytest.approx(0.10)
    assert bool(two.strategy.candidates.active[0])


def test_evaluation_starts_are_drawn_once_and_reused(authors):
    trainer, state = authors
    hp = _with(trainer, query_every=1000, w=1.0)
    one, _ = trainer.iteration(state, hp)
    two, _ = trainer.iteration(one, hp)
    c1, c2 = one.strategy.candidates, two.strategy.candidates
    assert bool(c1.has_starts[0])
    np.testing.assert_array_equal(np.asarray(c1.starts[0]), np.asarray(c2.starts[0]))


def test_the_budget_counts_the_base_demo(authors):
    trainer, state = authors
    hp = _with(trainer, query_every=1, w=1.0, demo_budget=3)
    for _ in range(4):
        state, m = trainer.iteration(state, hp)
    assert int(state.strategy.n_queried) == 2  # N_d = 3 demos: the base demo and two queries
    assert trainer.iteration._cache_size() == 1
