"""EARLY (clfd_jax/methods/early.py): the pool / threshold / query rules and the TD-error U as
pure functions on hand-made cases, then one tiny Trainer for the in-graph iteration (on the point
hand, ``conftest.POINT``: the Reach task's rules without MJX compiles)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from clfd_jax.agents import awac, sac
from clfd_jax.config import load_config, paper_setting
from clfd_jax.core.trainer import Trainer
from clfd_jax.methods import early as E
from envs import demo_pool
from envs.trajectory import Trajectory
from conftest import POINT

P, D = 20, 4  # pool size, start size


def _pool(us) -> E.UncertaintyPool:
    """A pool after pushing ``us`` in order; pair i has start (i, 0, 0, 0)."""
    pool = E.UncertaintyPool.create(P, D)
    for i, u in enumerate(us):
        pool = E.push(pool, jnp.float32(u), jnp.array([i, 0, 0, 0], jnp.float32))
    return pool


# --------------------------------------------------------------------------- pure rules


@pytest.mark.parametrize("rho", [0.3, 0.55, 0.01, 1.0, 0.35, 0.05, 0.5])
def test_threshold_index_matches_the_reference_formula(rho):
    expected = max(int(P * rho) - 1, 0)  # EARLY's code, in float64
    assert int(E.threshold_index(P, jnp.float32(rho))) == expected
    us = np.random.default_rng(0).permutation(P).astype(np.float32)
    assert float(E.threshold(_pool(us), jnp.float32(rho))) == np.sort(us)[::-1][expected]


def test_threshold_is_traced():
    f = jax.jit(E.threshold)
    pool = _pool(range(P))
    assert [float(f(pool, jnp.float32(r))) for r in (0.3, 0.55, 1.0)] == [14.0, 9.0, 0.0]
    assert f._cache_size() == 1


def test_fifo_evicts_the_oldest_pair():
    pool = _pool(range(P - 1))
    assert not bool(pool.full) and int(pool.count) == P - 1
    pool = _pool(range(P + 5))
    assert bool(pool.full) and int(pool.count) == P
    np.testing.assert_array_equal(pool.u, np.arange(5, P + 5))
    np.testing.assert_array_equal(pool.start[:, 0], np.arange(5, P + 5))  # pairs stay together


def test_query_start_is_the_start_of_the_highest_u():
    us = np.random.default_rng(1).normal(size=P + 3)
    pool = _pool(us)
    i = int(np.argmax(us[3:])) + 3
    np.testing.assert_array_equal(E.query_start(pool), [i, 0, 0, 0])


def test_query_only_once_full_above_threshold_and_within_budget():
    rho, budget = jnp.float32(0.3), jnp.int32(2)
    not_full = _pool(range(P - 1))
    assert not bool(E.wants_query(not_full, jnp.float32(100.0), jnp.float32(1.0), 0, budget))
    full = _pool(range(P))  # threshold at rho 0.3: the 6th largest, 14
    assert bool(E.wants_query(full, jnp.float32(14.0), rho, 0, budget))
    assert not bool(E.wants_query(full, jnp.float32(13.9), rho, 0, budget))
    assert bool(E.wants_query(full, jnp.float32(19.0), rho, 1, budget))
    assert not bool(E.wants_query(full, jnp.float32(19.0), rho, 2, budget))  # budget spent


def test_decide_judges_an_episode_against_the_pool_before_it_then_pushes_it():
    """EARLY's code's order: threshold of the 20 before, argmax over those and the episode (the
    older of equal ones), then the FIFO push; the queried entry stays with its U."""
    rho, budget = jnp.float32(0.3), jnp.int32(5)
    full = _pool(range(P))  # U 0..19, threshold at rho 0.3: 14
    start = jnp.array([99, 0, 0, 0], jnp.float32)
    after, want, best = E.decide(full, jnp.float32(14.0), start, rho, 0, budget)
    assert bool(want)  # judged before the push: against 14, not against 15 (pool 1..19 and 14)
    np.testing.assert_array_equal(best, [19, 0, 0, 0])  # the pool's maximum, not the episode
    np.testing.assert_array_equal(after.u, [*range(1, P), 14])
    _, want, best = E.decide(full, jnp.float32(25.0), start, rho, 0, budget)
    assert bool(want)
    np.testing.assert_array_equal(best, start)  # a new maximum queries its own start
    _, _, best = E.decide(full, jnp.float32(19.0), start, rho, 0, budget)
    np.testing.assert_array_equal(best, [19, 0, 0, 0])  # a tie: the older entry, as numpy's argmax
    not_full = _pool(range(P - 1))
    after, want, _ = E.decide(not_full, jnp.float32(100.0), start, rho, 0, budget)
    assert not bool(want) and bool(after.full)  # the episode that fills the pool does not query


# --------------------------------------------------------------------------- TD-error U


def test_mean_abs_td_counts_real_steps_only():
    q = jnp.array([1.0, 2.0, -1.0, 50.0])
    target = jnp.array([0.5, 4.0, 1.0, 0.0])
    valid = jnp.array([True, True, True, False])
    assert float(E.valid_mean(jnp.abs(target - q), valid)) == pytest.approx((0.5 + 2.0 + 2.0) / 3)


def test_episode_uncertainty_on_constant_critics():
    """Critics with zero output kernels are constants: online (2, 3) -> min 2, target (5, 1) -> V' = 1."""
    learner = awac.learner(load_config(None, [*paper_setting("reach_v0", "awac"),
                                              "learner.policy_hidden=[4]", "learner.critic_hidden=[4]"]))
    cfg = learner.static  # twin critics, discount 0.99 (configs/defaults.yaml)
    state = awac.init(jax.random.key(0), 5, 3, cfg)

    def constant(params, biases):
        out = params["params"]["ensemble"]["mlp"]["out"]
        out = {"kernel": jnp.zeros_like(out["kernel"]), "bias": jnp.array(biases, jnp.float32)[:, None]}
        return {"params": {"ensemble": {"mlp": {**params["params"]["ensemble"]["mlp"], "out": out}}}}

    state = state.replace(critic_params=constant(state.critic_params, [2.0, 3.0]),
                          target_critic_params=constant(state.target_critic_params, [5.0, 1.0]))
    T = 4
    rng = np.random.default_rng(0)
    traj = Trajectory(
        obs=jnp.asarray(rng.normal(size=(T, 5)), jnp.float32),
        action=jnp.asarray(rng.uniform(-1, 1, (T, 3)), jnp.float32),
        reward=jnp.array([-1.0, -1.0, 1000.0, 0.0]), next_obs=jnp.asarray(rng.normal(size=(T, 5)), jnp.float32),
        done=jnp.array([0.0, 0.0, 1.0, 0.0]), valid=jnp.array([True, True, True, False]),
        states=jnp.zeros((T + 1, 3)), length=jnp.int32(3), success=jnp.array(True),
    )
    u = E.episode_uncertainty(state, traj, jax.random.key(1), learner.hparams, learner)
    td = [abs(-1 + 0.99 * 1 - 2), abs(-1 + 0.99 * 1 - 2), abs(1000 - 2)]
    assert float(u) == pytest.approx(np.mean(td), rel=1e-6)


# --------------------------------------------------------------------------- the method in-graph


@pytest.fixture(scope="module")
def early(tiny):
    # pool of 2 = the 2 episodes of one iteration: the pool is full from the first iteration on.
    cfg = load_config(None, [*paper_setting("reach_v0", "early"), *tiny("early", "early.pool_size=2", POINT)])
    trainer = Trainer(cfg)
    pool = demo_pool.build(trainer.env, jax.random.PRNGKey(0), size=4)
    return trainer, trainer.init(jax.random.PRNGKey(1), pool), pool


def _with(trainer, **kw):
    m = trainer.hp.method
    return trainer.hp.replace(method=m.replace(**{k: jnp.asarray(v, getattr(m, k).dtype) for k, v in kw.items()}))


def test_init_puts_one_pool_demo_in_D(early):
    trainer, state, pool = early
    centre = trainer.env.start_line(jnp.zeros(()))
    first = demo_pool.closest_start(pool, centre)
    assert int(state.demo_buffer.size) == int(first.length) and trainer.method.max_demos() == 1 + 2
    assert int(state.env_steps) == 0 and int(state.strategy.n_queried) == 0


def _replay(pool, u, starts, rho, n_queried, budget):
    """EARLY's decisions for one iteration's episodes (U ``u``, starts ``starts``) from ``pool``."""
    wants, bests = [], []
    for u_i, s_i in zip(u, starts):
        pool, want, best = E.decide(pool, u_i, s_i, rho, n_queried + sum(wants), budget)
        wants.append(int(want))
        bests.append(np.asarray(best))
    return wants, bests


def test_each_episode_is_judged_against_the_pool_before_it(early):
    trainer, state, _ = early
    hp = _with(trainer, rho=1e-3)  # index 0: an episode queries when its U tops the pool before it
    first, m = trainer.iteration(state, hp)
    assert int(m["queried"]) == 0 and np.isnan(float(m["threshold"]))  # the pool filled during this iteration
    second, m = trainer.iteration(first, hp)
    before, after = first.strategy.uncertainty, second.strategy.uncertainty
    wants, _ = _replay(before, after.u, after.start, hp.method.rho, 0, hp.method.demo_budget)
    assert int(m["queried"]) == sum(wants)
    assert float(m["threshold"]) == max(float(before.u[-1]), float(after.u[0]))  # the 2nd episode's pool
    assert np.isfinite(float(m["uncertainty"]))
    assert float(m["uncertainty"]) == pytest.approx(float(np.mean(after.u)), rel=1e-6)


def test_queries_follow_the_rule_and_the_budget(early):
    trainer, state, pool = early
    hp = _with(trainer, rho=1.0, demo_budget=1)  # rho 1: the threshold is the pool's smallest U
    d_before, steps = int(state.demo_buffer.size), []
    for _ in range(6):
        before = state
        state, m = trainer.iteration(state, hp)
        steps.append(int(state.env_steps) - int(before.env_steps))
        b, a = before.strategy.uncertainty, state.strategy.uncertainty
        wants, bests = _replay(b, a.u, a.start, hp.method.rho, before.strategy.n_queried, hp.method.demo_budget)
        assert int(m["queried"]) == sum(wants)
        if sum(wants):  # the start asked is the replayed one: the top U before or of the episode
            np.testing.assert_array_equal(state.strategy.query_starts[0], bests[wants.index(1)])
            assert int(state.strategy.query_env_steps[0]) == int(before.env_steps) + int(m["train_steps"])
        # demo steps count as env steps and are trained on
        assert steps[-1] == int(m["train_steps"]) + int(m["demo_steps"])
        assert int(m["updates"]) == steps[-1] and float(m["finite"]) == 1.0
    assert int(state.strategy.n_queried) == 1, "six iterations of rho 1 should have spent a budget of 1"
    demo = demo_pool.closest_start(pool, state.strategy.query_starts[0])  # the pool demonstrator's answer
    assert int(state.demo_buffer.size) == d_before + int(demo.length)
    assert trainer.iteration._cache_size() == 1  # rho and the budget are traced


def test_a_speculative_iteration_simulates_and_updates_nothing(early):
    """``live`` false (a run waiting in a vmapped segment): no training step, no update, also
    none for a demo its discarded episodes would have queried."""
    trainer, state, _ = early
    _, m = trainer.iteration(state.replace(live=jnp.zeros((), jnp.bool_)), _with(trainer, rho=1.0, demo_budget=1))
    assert int(m["train_steps"]) == 0 and int(m["updates"]) == 0


# --------------------------------------------------------------------------- EARLY on its own SAC-v1


def test_episode_uncertainty_with_sac_uses_the_value_target():
    """SAC-v1's critic target is V'(s'): constant Q's (2, 3) -> min 2, constant V' = 1."""
    learner = sac.learner(load_config(None, [*paper_setting("reach_v0", "early"),
                                             "learner.policy_hidden=[4]", "learner.critic_hidden=[4]"]))
    cfg = learner.static  # twin Q networks, discount 0.99 (configs/protocols/paper/early.yaml)
    state = sac.init(jax.random.key(0), 5, 3, cfg)
    q_out = state.critic_params["params"]["ensemble"]["mlp"]["out"]
    critic = {"params": {"ensemble": {"mlp": {**state.critic_params["params"]["ensemble"]["mlp"], "out": {
        "kernel": jnp.zeros_like(q_out["kernel"]), "bias": jnp.array([[2.0], [3.0]])}}}}}
    v_out = state.target_value_params["params"]["out"]
    target_v = {"params": {**state.target_value_params["params"], "out": {
        "kernel": jnp.zeros_like(v_out["kernel"]), "bias": jnp.array([1.0])}}}
    state = state.replace(critic_params=critic, target_value_params=target_v)
    T, rng = 4, np.random.default_rng(0)
    obs, action, next_obs = (jnp.asarray(rng.normal(size=(T, n)), jnp.float32) for n in (5, 3, 5))
    traj = Trajectory(obs=obs, action=jnp.tanh(action), reward=jnp.array([-1.0, -1.0, 1000.0, 0.0]), next_obs=next_obs,
                      done=jnp.array([0.0, 0.0, 1.0, 0.0]), valid=jnp.arange(T) < 3, states=jnp.zeros((T + 1, 3)),
                      length=jnp.int32(3), success=jnp.array(True))
    u = E.episode_uncertainty(state, traj, jax.random.key(1), learner.hparams, learner)
    assert float(u) == pytest.approx(np.mean([abs(-1 + 0.99 - 2), abs(-1 + 0.99 - 2), abs(1000 - 2)]), rel=1e-6)


def test_early_learner_picks_the_learner(early, tiny):
    trainer, _, _ = early
    picked = {}
    for name in ("awac", "sac"):
        cfg = load_config(None, [*paper_setting("reach_v0", "early"), *tiny("early", f"early.learner={name}", POINT)])
        picked[name] = E.Early(cfg, trainer.env).learner().metrics
    assert picked == {"awac": awac.AWACMetrics, "sac": sac.SACMetrics}


def test_an_iteration_trains_sac(early, tiny):
    trainer, _, pool = early
    cfg = load_config(None, [*paper_setting("reach_v0", "early"),
                             *tiny("early", "early.pool_size=2", "early.learner=sac", POINT)])
    trainer = trainer.for_config(cfg)  # the fixture's compiled program when it already trains SAC
    state = trainer.init(jax.random.PRNGKey(1), pool)
    assert isinstance(state.learner, sac.SACState) and isinstance(trainer.hp.learner, sac.SACHparams)
    queried, updates = 0, 0
    for _ in range(6):  # rho 1 on a full pool: a query within a few iterations, then the budget is spent
        state, m = trainer.iteration(state, _with(trainer, rho=1.0, demo_budget=1))
        queried += int(m["queried"])
        updates += int(m["updates"])
        assert float(m["finite"]) == 1.0 and int(m["updates"]) == int(m["train_steps"]) + int(m["demo_steps"])
    assert queried == 1 and updates == int(state.learner.step)
    assert np.isfinite(float(m["value_loss"])) and np.all(np.asarray(state.strategy.uncertainty.u) >= 0)
