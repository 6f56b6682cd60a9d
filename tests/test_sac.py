"""SAC-v1 learner (clfd_jax/agents/sac.py) against float64 NumPy references of its losses (the
forward passes are test_awac's), the tanh-Gaussian density, acting, Polyak on V' alone,
learning on a fixed batch, no recompiles; then ``Learner.td_error`` of all three learners
against its definition."""

from __future__ import annotations

import dataclasses
import functools
import math
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_awac import cast, make_batch, noisy, np_critic_i, np_mlp, np_policy, np_tree

from clfd_jax.agents import LEARNERS, networks
from clfd_jax.agents import sac as S
from clfd_jax.config import load_config, paper_setting

OBS, ACT, B = 5, 3, 16
# EARLY's SAC-v1 (protocol paper) with tiny networks and the policy regulariser on, as a run builds it
CFG = S.learner(load_config(None, [*paper_setting("reach_v0", "early"),
    "learner.policy_hidden=[8, 8]", "learner.critic_hidden=[8, 8]", "sac.policy_reg=1.0e-3"])).static
HP = S.SACHparams.create(actor_lr=1e-3, critic_lr=1e-3, discount=0.9, tau=0.1, alpha=0.7)
jit_update = jax.jit(S.update, static_argnames="cfg")
jit_init = jax.jit(S.init, static_argnums=(1, 2, 3))


def _noisy(state, seed, scale=0.5):
    """Every network parameter (the ``*_params`` fields) plus scale * N(0, 1), each its own draw
    (targets then differ from the online nets), drawn on the host; optimiser states stay as they are."""
    rng = np.random.default_rng(seed)
    return state.replace(**{f.name: noisy(getattr(state, f.name), rng, scale)
                            for f in dataclasses.fields(state) if f.name.endswith("_params")})


@functools.lru_cache(maxsize=None)
def _state(key=0) -> S.SACState:
    return _noisy(jit_init(jax.random.key(key), OBS, ACT, CFG), 100 + key)


def _batch(key=1) -> networks.Batch:
    return networks.as_batch(make_batch(key))


def _np(x):
    return np.asarray(x, np.float64)


# --------------------------------------------------------------------------- NumPy reference


def np_v(vp, obs, cfg):
    return np_mlp(np_tree(vp)["params"], obs, len(cfg.critic_hidden), cfg.layer_norm)[0][..., 0]


def np_min_q(cp, obs, action, cfg):
    cp = np_tree(cp)
    return np.min([np_critic_i(cp, i, obs, action, cfg)[0] for i in range(cfg.num_critics)], axis=0)


def np_tanh_log_prob(mean, log_std, u):
    gauss = -0.5 * ((u - mean) / np.exp(log_std)) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
    return np.sum(gauss - np.log(1.0 - np.tanh(u) ** 2 + 1e-6), axis=-1)


def np_losses(state, b, noise, hp, cfg):
    """(Q loss, V loss, policy loss) from the pre-update parameters, in float64."""
    obs, a, r, next_obs, d = (_np(getattr(b, k)) for k in ("obs", "action", "reward", "next_obs", "done"))
    alpha, gamma = float(hp.alpha), float(hp.discount)
    y = r + gamma * (1 - d) * np_v(state.target_value_params, next_obs, cfg)  # V', not V
    cp = np_tree(state.critic_params)
    q_loss = sum(np.mean((np_critic_i(cp, i, obs, a, cfg)[0] - y) ** 2) for i in range(cfg.num_critics))
    out = np_mlp(np_tree(state.policy_params)["params"], obs, len(cfg.policy_hidden), False)[0]
    mean, log_std = out[:, :ACT], np.clip(out[:, ACT:], cfg.log_std_min, cfg.log_std_max)
    u = mean + np.exp(log_std) * noise
    logp = np_tanh_log_prob(mean, log_std, u)
    q_pi = np_min_q(state.critic_params, obs, np.tanh(u), cfg)
    v_loss = np.mean((np_v(state.value_params, obs, cfg) - (q_pi - alpha * logp)) ** 2)
    p_loss = np.mean(alpha * logp - q_pi) + cfg.policy_reg * (np.mean(mean**2) + np.mean(log_std**2))
    return q_loss, v_loss, p_loss


# --------------------------------------------------------------------------- the losses


def test_losses_match_numpy_reference():
    """In float64: with O(1) parameters tanh saturates, and float32's 1 - tanh(u)^2 keeps few digits."""
    state, b = _state(), _batch()  # float32, as a run's: the float64 test casts them
    with jax.enable_x64(True):
        state, b, hp, key = cast(state, np.float64), cast(b, np.float64), cast(HP, np.float64), jax.random.key(7)
        noise = _np(jax.random.normal(key, (B, ACT), jnp.float64))  # what ``sample`` draws from the update's key
        q_loss, v_loss, p_loss = np_losses(state, b, noise, hp, CFG)
        _, m = jit_update(state, b, jnp.zeros(B, bool), key, hp, CFG)
        np.testing.assert_allclose([float(m.critic_loss), float(m.value_loss), float(m.policy_loss)],
                                   [q_loss, v_loss, p_loss], rtol=1e-9)
        assert bool(m.finite)


def test_policy_regulariser_weight_is_the_config_field():
    state, b, key = _state(), _batch(), jax.random.key(3)
    policy_loss = jax.jit(S.policy_loss, static_argnames="cfg")
    loss = {w: float(policy_loss(state.policy_params, state.critic_params, b.obs, key, HP,
                                   dataclasses.replace(CFG, policy_reg=w))[0]) for w in (0.0, 0.5)}
    mean, log_std = S.policy_dist(state.policy_params, b.obs, CFG)
    reg = float(jnp.mean(mean**2) + jnp.mean(log_std**2))
    assert loss[0.5] - loss[0.0] == pytest.approx(0.5 * reg, rel=1e-4)


def test_tanh_gaussian_log_prob():
    rng = np.random.default_rng(0)
    mean, log_std, u = rng.normal(size=(3, 6, ACT)) * np.array([1.0, 0.5, 2.0])[:, None, None]
    ours = S.tanh_log_prob(*(jnp.asarray(x, jnp.float32) for x in (mean, log_std, u)))
    np.testing.assert_allclose(ours, np_tanh_log_prob(mean, log_std, u), rtol=1e-5, atol=1e-5)
    # a density over the squashed action: exp(log pi) integrates to 1 over a in (-1, 1) (1-D)
    a = np.linspace(-1 + 1e-6, 1 - 1e-6, 400_001)
    m, ls = jnp.full((a.size, 1), 0.3), jnp.full((a.size, 1), math.log(0.6))
    density = np.exp(np.asarray(S.tanh_log_prob(m, ls, jnp.asarray(np.arctanh(a)[:, None], jnp.float32)), np.float64))
    assert np.trapezoid(density, a) == pytest.approx(1.0, abs=2e-3)


def test_log_std_is_state_dependent_and_clamped():
    state = _noisy(jit_init(jax.random.key(0), OBS, ACT, CFG), 1, scale=30.0)
    _, log_std = S.policy_dist(state.policy_params, jax.random.normal(jax.random.key(2), (256, OBS)), CFG)
    assert float(jnp.min(log_std)) == CFG.log_std_min and float(jnp.max(log_std)) == CFG.log_std_max
    assert float(jnp.std(log_std[:, 0])) > 0  # varies with the state


def test_acting():
    state, obs, key = _state(), jax.random.normal(jax.random.key(4), (64, OBS)), jax.random.key(5)
    mean, log_std = S.policy_dist(state.policy_params, obs, CFG)
    np.testing.assert_array_equal(S.act(state, obs, key, CFG, deterministic=True), jnp.tanh(mean))
    sampled = S.act(state, obs, key, CFG, jnp.array(False))
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    np.testing.assert_allclose(sampled, jnp.tanh(u), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(sampled, S.sample(state.policy_params, obs, key, CFG)[0])
    assert float(jnp.max(jnp.abs(sampled))) <= 1.0


# --------------------------------------------------------------------------- the update


def test_polyak_moves_v_target_only():
    state, b = _state(), _batch()
    new, _ = jit_update(state, b, jnp.zeros(B, bool), jax.random.key(0), HP, CFG)
    tau = float(HP.tau)
    jax.tree.map(lambda t, v, n: np.testing.assert_allclose(n, (1 - tau) * t + tau * v, rtol=1e-5, atol=1e-6),
                 state.target_value_params, new.value_params, new.target_value_params)
    assert [f.name for f in dataclasses.fields(new) if f.name.startswith("target")] == ["target_value_params"]
    for old, upd in ((state.critic_params, new.critic_params), (state.value_params, new.value_params),
                     (state.policy_params, new.policy_params)):  # every online net took an Adam step
        assert any(not np.array_equal(x, y) for x, y in zip(jax.tree.leaves(old), jax.tree.leaves(upd)))
    assert int(new.step) == 1


def test_updates_lower_the_critic_loss_on_a_fixed_batch():
    state, b = jit_init(jax.random.key(0), OBS, ACT, CFG), _batch(3)
    losses = []
    for i in range(50):
        state, m = jit_update(state, b, jnp.zeros(B, bool), jax.random.key(i),
                              HP.replace(critic_lr=jnp.float32(1e-2)), CFG)
        losses.append(float(m.critic_loss))
        assert bool(m.finite)
    assert losses[-1] < 0.25 * losses[0]


def test_update_does_not_recompile_on_new_hparams():
    state, sizes = _state(), []
    for i, alpha in enumerate((1.0, 0.2)):
        hp = S.SACHparams.create(actor_lr=1e-3 * (i + 1), critic_lr=3e-4, discount=0.99 - 0.1 * i,
                                 tau=0.01, alpha=alpha)
        state, m = jit_update(state, _batch(i), jnp.arange(B) < i, jax.random.key(i), hp, CFG)
        sizes.append(jit_update._cache_size())  # the cache may hold other tests' programs (float64) too
        assert bool(m.finite)
    assert sizes[1] == sizes[0]


# --------------------------------------------------------------------------- Learner.td_error

SMALL = ["method.protocol=shared", "learner.policy_hidden=[8]", "learner.critic_hidden=[8, 8]",
         "learner.layer_norm=true",
         "learner.discount=0.9", "sac.alpha=0.5"]


def _learner_case(name):
    """(learner, its state with O(1) random parameters, the critic's shape settings); one config
    for all three learners, so each ignores the others' keys."""
    cfg = load_config(None, SMALL, unread="ignore")
    learner = LEARNERS[name].learner(cfg)
    state = _noisy(learner.init(jax.random.key(0), OBS, ACT), 1)
    L = cfg.learner
    shapes = types.SimpleNamespace(critic_hidden=L.critic_hidden, layer_norm=L.layer_norm, num_critics=L.num_critics)
    return cfg, learner, state, shapes


@pytest.mark.parametrize("name", ["awac", "sac", "ddpgfd_bc"])
def test_td_error_is_the_learners_own_critic_target(name):
    cfg, learner, state, shapes = _learner_case(name)
    b, key = _batch(2), jax.random.key(9)
    obs, a, r, next_obs, d = (_np(getattr(b, k)) for k in ("obs", "action", "reward", "next_obs", "done"))
    if name == "awac":  # r + g (1 - d) min_i Q'_i(s', a'), a' ~ pi(s') clipped, noise N(0, 1) from the key
        mean, log_std, _ = np_policy(np_tree(state.policy_params), next_obs, learner.static)
        a_next = np.clip(mean + np.exp(log_std) * _np(jax.random.normal(key, (B, ACT))), -1, 1)
        next_v = np_min_q(state.target_critic_params, next_obs, a_next, shapes)
    elif name == "sac":  # r + g (1 - d) V'(s')
        next_v = np_v(state.target_value_params, next_obs, shapes)
    else:  # r + g (1 - d) min_i Q'_i(s', pi'(s'))
        n_hidden = len(cfg.learner.policy_hidden)
        pi_next = np.tanh(np_mlp(np_tree(state.target_actor_params)["params"], next_obs, n_hidden, False)[0])
        next_v = np_min_q(state.target_critic_params, next_obs, pi_next, shapes)
    expected = np.abs(r + 0.9 * (1 - d) * next_v - np_min_q(state.critic_params, obs, a, shapes))
    td_error = jax.jit(learner.td_error)(state, b, key, learner.hparams)
    np.testing.assert_allclose(td_error, expected, rtol=1e-4, atol=1e-4)
