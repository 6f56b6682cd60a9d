"""DDPGfD-BC learner (clfd_jax/agents/ddpgfd_bc.py): the Q-filter and the BC term on hand-computed
NumPy cases, the loss composition, targets and Polyak, acting, no recompiles; then the method
on the Trainer's learner seam (on the point hand, ``conftest.POINT``); the HER baselines' random_eps and
action_l2."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_awac import noisy

from clfd_jax.agents import ddpgfd_bc as G
from clfd_jax.agents import networks
from clfd_jax.config import load_config, paper_setting
from clfd_jax.core.trainer import Trainer
from envs import demo_pool
from conftest import POINT

OBS, ACT, B = 5, 3, 8
# the shared protocol's DDPGfD-BC (twin LayerNorm critics, Gaussian exploration alone, unclipped
# targets) with tiny networks, as a run builds it
LEARNER = G.learner(load_config(None, [*paper_setting("reach_v0", "ddpgfd_bc"),
    "method.protocol=shared", "learner.policy_hidden=[8, 8]", "learner.critic_hidden=[8]"]))
CFG, HP = LEARNER.static, LEARNER.hparams
IS_DEMO = jnp.arange(B) < 3


def _hp(**values) -> G.DDPGfDBCHparams:
    """``HP`` with ``values`` in place of its own (float32, as a run's)."""
    return HP.replace(**{k: jnp.float32(v) for k, v in values.items()})


def _batch(key) -> networks.Batch:
    k = jax.random.split(key, 4)
    return networks.Batch(
        obs=jax.random.normal(k[0], (B, OBS)), action=jax.random.uniform(k[1], (B, ACT), minval=-1, maxval=1),
        reward=jax.random.normal(k[2], (B,)), next_obs=jax.random.normal(k[3], (B, OBS)),
        done=(jnp.arange(B) % 3 == 0).astype(jnp.float32),
    )


@functools.lru_cache(maxsize=None)
def _fresh(key=0) -> G.DDPGfDBCState:
    """``G.init``, compiled once."""
    return jax.jit(G.init, static_argnums=(1, 2, 3))(jax.random.key(key), OBS, ACT, CFG)


@functools.lru_cache(maxsize=None)
def _state(key=0) -> G.DDPGfDBCState:
    """A learner whose output layers are not near zero (rlkit-style init makes Q and pi ~ 0)."""
    s, rng = _fresh(key), np.random.default_rng(10 + key)
    return s.replace(actor_params=noisy(s.actor_params, rng, 0.5), critic_params=noisy(s.critic_params, rng, 0.5))


# --------------------------------------------------------------------------- the two terms by hand


def test_q_filter_hand_case():
    q_data = jnp.array([1.0, 0.0, 2.0, 5.0, -1.0])
    q_pi = jnp.array([0.0, 1.0, 2.0, 0.0, -2.0])
    is_demo = jnp.array([True, True, True, False, True])
    # kept: demo rows where the demo action beats the policy's (strictly); ties and roll-out rows are not
    np.testing.assert_array_equal(G.q_filter(q_data, q_pi, is_demo), [1.0, 0.0, 0.0, 0.0, 1.0])


def test_bc_loss_hand_case():
    pi = np.array([[0.5, 0.0], [0.0, 0.0], [1.0, 1.0], [0.2, -0.2]], np.float32)
    a = np.array([[0.0, 0.0], [1.0, 1.0], [0.0, -1.0], [0.0, 0.0]], np.float32)
    mask = np.array([1.0, 0.0, 1.0, 0.0], np.float32)
    is_demo = np.array([True, True, True, False])
    expected = (0.25 + (1.0 + 4.0)) / 3  # lambda2 = 1 / N_D, N_D = 3 demo rows (filtered ones included)
    loss = G.bc_loss(jnp.asarray(pi), jnp.asarray(a), jnp.asarray(mask), jnp.asarray(is_demo))
    assert float(loss) == pytest.approx(expected)
    none = np.zeros(4, bool)
    assert float(G.bc_loss(jnp.asarray(pi), jnp.asarray(a), jnp.zeros(4), jnp.asarray(none))) == 0.0  # no demo rows


def test_actor_loss_composition_against_numpy():
    s, batch = _state(), _batch(jax.random.key(1))
    hp = _hp(lambda1=0.3)
    loss, (q_pi_mean, bc, keep) = G.actor_loss(s.actor_params, s.critic_params, batch, IS_DEMO, hp, CFG)
    pi = np.asarray(G.policy(s.actor_params, batch.obs, CFG), np.float64)

    def q_all(a):
        return np.asarray(networks.make_critic(CFG).apply(s.critic_params, batch.obs, jnp.asarray(a, jnp.float32)))

    q_pi, q_data = q_all(pi).min(0), q_all(batch.action).min(0)
    demo = np.asarray(IS_DEMO)
    m = demo & (q_data > q_pi)
    bc_np = np.sum(m * np.sum((pi - np.asarray(batch.action)) ** 2, -1)) / demo.sum()
    np.testing.assert_allclose(float(loss), -0.3 * q_pi.mean() + bc_np, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose([float(q_pi_mean), float(bc), float(keep)], [q_pi.mean(), bc_np, m.sum() / demo.sum()],
                               rtol=1e-5, atol=1e-6)


# the actor loss's gradient in the actor parameters (hparams traced: one compile for every value)
actor_grad = jax.jit(jax.grad(lambda p, critic, b, hp: G.actor_loss(p, critic, b, IS_DEMO, hp, CFG)[0]))


def test_bc_gradient_reaches_only_filtered_demo_rows():
    """With lambda1 = 0 the actor gradient is the BC term's: changing a roll-out row's or a
    filtered-out demo row's action must not change it."""
    s, batch = _state(), _batch(jax.random.key(2))
    hp = _hp(lambda1=0.0)
    grad = lambda b: actor_grad(s.actor_params, s.critic_params, b, hp)  # noqa: E731
    pi = G.policy(s.actor_params, batch.obs, CFG)
    q_pi = G.min_q(s.critic_params, batch.obs, pi, CFG)
    q_data = G.min_q(s.critic_params, batch.obs, batch.action, CFG)
    ignored = ~np.asarray(G.q_filter(q_data, q_pi, IS_DEMO)).astype(bool)
    # move ignored rows' actions to the policy's own action: Q(s, a) = Q(s, pi(s)) keeps them filtered out
    moved = batch.replace(action=jnp.where(jnp.asarray(ignored)[:, None], pi, batch.action))
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7), grad(batch), grad(moved))


# --------------------------------------------------------------------------- update, targets, acting

jit_update = jax.jit(G.update, static_argnames="cfg")


def test_critic_target_and_polyak():
    s, batch = _state(), _batch(jax.random.key(3))
    hp = _hp(discount=0.9, tau=0.1)
    _, (_, q_target_mean) = G.critic_loss(s.critic_params, s.target_actor_params,
                                          s.target_critic_params, batch, hp, CFG)
    next_pi = G.policy(s.target_actor_params, batch.next_obs, CFG)
    next_q = np.asarray(G.min_q(s.target_critic_params, batch.next_obs, next_pi, CFG))
    y = np.asarray(batch.reward) + 0.9 * (1 - np.asarray(batch.done)) * next_q
    assert float(q_target_mean) == pytest.approx(y.mean(), rel=1e-5)
    new, m = jit_update(s, batch, IS_DEMO, jax.random.key(0), hp, CFG)
    for old_t, online, new_t in ((s.target_actor_params, new.actor_params, new.target_actor_params),
                                 (s.target_critic_params, new.critic_params, new.target_critic_params)):
        jax.tree.map(lambda o, n, t: np.testing.assert_allclose(t, 0.9 * o + 0.1 * n, rtol=1e-5, atol=1e-7),
                     old_t, online, new_t)
    assert bool(m.finite) and int(new.step) == 1


def test_update_does_not_recompile():
    s = _state()
    for i, lam in enumerate([1e-3, 0.5, 0.0]):
        hp = _hp(lambda1=lam, actor_lr=1e-3 * (i + 1))
        s, m = jit_update(s, _batch(jax.random.key(i)), jnp.arange(B) < i + 1, jax.random.key(i), hp, CFG)
        assert bool(m.finite)
    assert jit_update._cache_size() == 1


def test_act_noise_and_determinism():
    s = _fresh()  # pi ~ 0 at init: clipping at +-1 is negligible
    obs = jax.random.normal(jax.random.key(1), (4000, OBS))
    pi = G.policy(s.actor_params, obs, CFG)
    np.testing.assert_array_equal(G.act(s, obs, jax.random.key(2), CFG, deterministic=True), pi)
    noisy = G.act(s, obs, jax.random.key(2), CFG, jnp.array(False))
    assert float(jnp.std(noisy - pi)) == pytest.approx(CFG.exploration_std, rel=0.05)
    assert float(jnp.max(jnp.abs(noisy))) <= 1.0


# --------------------------------------------------------------------------- the method on the seam


@pytest.fixture(scope="module")
def ddpgfd(tiny):
    cfg = load_config(None, [*paper_setting("reach_v0", "ddpgfd_bc"), *tiny("ddpgfd_bc", POINT)])
    trainer = Trainer(cfg)
    pool = demo_pool.build(trainer.env, jax.random.PRNGKey(0), size=4)
    return trainer, trainer.init(jax.random.PRNGKey(1), pool)


def test_method_learns_with_ddpgfd_bc_from_offline_demos(ddpgfd):
    trainer, state = ddpgfd
    assert isinstance(state.learner, G.DDPGfDBCState) and isinstance(trainer.hp.learner, G.DDPGfDBCHparams)
    assert int(state.demo_buffer.size) > 0 and int(state.env_steps) == 0  # 2 offline demos (tiny), not counted
    rates = []
    for lam in (1e-3, 0.1):
        hp = trainer.hp.replace(learner=trainer.hp.learner.replace(lambda1=jnp.float32(lam)))
        state, m = trainer.iteration(state, hp)
        assert float(m["finite"]) == 1.0 and int(m["updates"]) == int(m["train_steps"]) > 0
        rate = float(m["q_filter_rate"])
        assert 0.0 <= rate <= 1.0
        assert (float(m["bc_loss"]) > 0.0) == (rate > 0.0)  # the BC term covers the demo rows the Q-filter passes
        rates.append(rate)
    assert rates[0] > 0.0  # demo rows reached the update
    assert trainer.iteration._cache_size() == 1


# --------------------------------------------------------------------------- HER baselines' knobs


def test_random_eps_replaces_that_share_of_training_actions_by_uniform_ones():
    s = _fresh()
    obs, key = jax.random.normal(jax.random.key(1), (4000, OBS)), jax.random.key(2)
    pi = G.policy(s.actor_params, obs, CFG)
    gaussian = jnp.clip(pi + CFG.exploration_std * jax.random.normal(key, pi.shape), -1.0, 1.0)
    # random_eps 0: the key draws the noise alone
    np.testing.assert_array_equal(G.act(s, obs, key, CFG, jnp.array(False)), gaussian)
    for eps in (0.3, 1.0):
        cfg = dataclasses.replace(CFG, random_eps=eps)
        a = np.asarray(G.act(s, obs, key, cfg, jnp.array(False)))
        noisy = np.asarray(G._gaussian_noise(pi, jax.random.split(key, 3)[0], cfg))
        replaced = np.any(a != noisy, axis=-1)  # whole actions, not single components
        assert np.all(np.any(a == noisy, axis=-1) == ~replaced)
        assert replaced.mean() == pytest.approx(eps, abs=0.03)
        u = a[replaced]  # uniform in [-1, 1]^A: mean 0, std 1 / sqrt(3)
        assert np.abs(u).max() <= 1.0 and np.abs(u.mean()) < 0.03 and u.std() == pytest.approx(3**-0.5, rel=0.03)
        np.testing.assert_array_equal(G.act(s, obs, key, cfg, deterministic=True), pi)  # evaluation: never


def test_action_l2_adds_lambda1_times_its_weight_times_the_mean_square_action():
    s, batch = _state(), _batch(jax.random.key(4))
    loss = {}
    for w in (0.0, 1.0, 2.5):
        hp = _hp(lambda1=0.3, action_l2=w)
        loss[w] = float(G.actor_loss(s.actor_params, s.critic_params, batch, IS_DEMO, hp, CFG)[0])
    pi = np.asarray(G.policy(s.actor_params, batch.obs, CFG), np.float64)
    for w in (1.0, 2.5):  # HER baselines: lambda1 * action_l2 * reduce_mean(square(pi / max_u)), max_u = 1
        assert loss[w] - loss[0.0] == pytest.approx(0.3 * w * np.mean(pi**2), rel=1e-4)
    grad = actor_grad(s.actor_params, s.critic_params, batch, _hp(lambda1=0.0, action_l2=1.0))  # lambda1 = 0: off too
    grad_bc = actor_grad(s.actor_params, s.critic_params, batch, _hp(lambda1=0.0, action_l2=0.0))
    jax.tree.map(np.testing.assert_array_equal, grad, grad_bc)


def test_td_targets_are_clipped_to_the_configured_range_and_unbounded_under_the_shared_protocol():
    s, batch = _state(), _batch(jax.random.key(5))
    next_pi = G.policy(s.target_actor_params, batch.next_obs, CFG)
    next_q = np.asarray(G.min_q(s.target_critic_params, batch.next_obs, next_pi, CFG))
    y = np.asarray(batch.reward) + 0.9 * (1 - np.asarray(batch.done)) * next_q
    lo, hi = np.quantile(y, [0.25, 0.75])  # so that both bounds bite on some rows
    clipped = G.td_target(s.target_actor_params, s.target_critic_params, batch,
                          _hp(discount=0.9, target_low=lo, target_high=hi), CFG)
    np.testing.assert_allclose(clipped, np.clip(y, lo, hi), rtol=1e-5, atol=1e-6)
    assert (y < lo).any() and (y > hi).any()
    free = G.td_target(s.target_actor_params, s.target_critic_params, batch, _hp(discount=0.9), CFG)
    np.testing.assert_allclose(free, y, rtol=1e-5, atol=1e-6)
    # from a run config: null is no clip, a number is the bound (a traced value: no recompile);
    # the paper protocol clips to the tasks' return range, the shared one does not
    cfg = load_config(None, [*paper_setting("reach_v0", "ddpgfd_bc"), "method.protocol=shared"])
    assert (float(G.learner(cfg).hparams.target_low), float(G.learner(cfg).hparams.target_high)) == (-np.inf, np.inf)
    cfg = load_config(None, [*paper_setting("reach_v0", "ddpgfd_bc"),
                             "ddpgfd_bc.target_low=null", "ddpgfd_bc.target_high=null"])
    assert (float(G.learner(cfg).hparams.target_low), float(G.learner(cfg).hparams.target_high)) == (-np.inf, np.inf)
    cfg = load_config(None, paper_setting("reach_v0", "ddpgfd_bc"))
    assert (float(G.learner(cfg).hparams.target_low), float(G.learner(cfg).hparams.target_high)) == (-1120.0, 1000.0)
    with pytest.raises(ValueError, match=r"target_low\b.* must be below"):
        G.learner(load_config(None, [*paper_setting("reach_v0", "ddpgfd_bc"),
                                     "ddpgfd_bc.target_low=5", "ddpgfd_bc.target_high=5"]))
