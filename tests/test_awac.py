"""AWAC learner (clfd_jax/agents/awac.py) against an independent float64 NumPy reference.

The reference below re-implements the forward passes (Dense, LayerNorm, ReLU, tanh, the
Gaussian policy), both losses, their gradients by hand-written backprop, Adam and the Polyak
update from the flax parameter pytrees. Its gradients are checked by finite differences, then
JAX (float64) losses, gradients and updated parameters are compared against it.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from clfd_jax.agents import awac, networks
from clfd_jax.config import ConfigError, load_config, paper_setting

OBS, ACT, B = 5, 3, 16
LN_EPS = 1e-6  # flax LayerNorm default
ADAM_B1, ADAM_B2, ADAM_EPS = 0.9, 0.999, 1e-8

# clfd's learner (twin LayerNorm critics, softmax weights) with tiny networks, as a run builds it
LEARNER = awac.learner(load_config(None, [*paper_setting("reach_v0", "awac"),
    "method.protocol=shared", "learner.policy_hidden=[8, 8]", "learner.critic_hidden=[8, 8]"]))
TINY, HP = LEARNER.static, LEARNER.hparams
CFGS = {
    "softmax": TINY,
    "clip": dataclasses.replace(TINY, weighting="clip", max_weight=1.5, value_samples=2),
    "policy_ln": dataclasses.replace(TINY, policy_layer_norm=True, layer_norm=False),
}

jit_update = jax.jit(awac.update, static_argnames="cfg")
jit_init = jax.jit(awac.init, static_argnums=(1, 2, 3))


# --------------------------------------------------------------------------- NumPy reference


def np_tree(tree):
    return jax.tree.map(lambda x: np.asarray(x, np.float64), tree)


def np_mlp(p, x, n_hidden, ln):
    """Forward of networks.MLP; returns (out, cache for np_mlp_backward)."""
    cache = []
    for i in range(n_hidden):
        z = x @ p[f"dense_{i}"]["kernel"] + p[f"dense_{i}"]["bias"]
        if ln:
            mu = z.mean(-1, keepdims=True)
            inv = 1.0 / np.sqrt(((z - mu) ** 2).mean(-1, keepdims=True) + LN_EPS)
            zh = (z - mu) * inv
            y = zh * p[f"norm_{i}"]["scale"] + p[f"norm_{i}"]["bias"]
        else:
            zh, inv, y = None, None, z
        cache.append((x, zh, inv, y))
        x = np.maximum(y, 0.0)
    out = x @ p["out"]["kernel"] + p["out"]["bias"]
    return out, (cache, x)


def np_mlp_backward(p, cache, dout, ln):
    """Gradients of sum(out * dout) w.r.t. the MLP parameters (2-D inputs)."""
    layers, last = cache
    g = {"out": {"kernel": last.T @ dout, "bias": dout.sum(0)}}
    dh = dout @ p["out"]["kernel"].T
    for i in reversed(range(len(layers))):
        x, zh, inv, y = layers[i]
        dy = dh * (y > 0)
        if ln:
            g[f"norm_{i}"] = {"scale": (dy * zh).sum(0), "bias": dy.sum(0)}
            dzh = dy * p[f"norm_{i}"]["scale"]
            dz = inv * (dzh - dzh.mean(-1, keepdims=True) - zh * (dzh * zh).mean(-1, keepdims=True))
        else:
            dz = dy
        g[f"dense_{i}"] = {"kernel": x.T @ dz, "bias": dz.sum(0)}
        dh = dz @ p[f"dense_{i}"]["kernel"].T
    return g


def np_critic_i(cp, i, obs, action, cfg):
    """Q_i(obs, action) -> (q [...], cache); cp is the critic variables dict."""
    p = jax.tree.map(lambda x: x[i], cp["params"]["ensemble"]["mlp"])
    out, cache = np_mlp(p, np.concatenate([obs, action], -1), len(cfg.critic_hidden), cfg.layer_norm)
    return out[..., 0], (p, cache)


def np_policy(pp, obs, cfg):
    p = pp["params"]
    pre, cache = np_mlp(p["mlp"], obs, len(cfg.policy_hidden), cfg.policy_layer_norm)
    sig = 1.0 / (1.0 + np.exp(-p["log_std"]))
    log_std = cfg.log_std_min + (cfg.log_std_max - cfg.log_std_min) * sig
    return np.tanh(pre), log_std, (cache, sig)


def np_critic_loss(cp, tp, pp, b, noise, discount, cfg):
    mean, log_std, _ = np_policy(pp, b["next_obs"], cfg)
    a_next = np.clip(mean + np.exp(log_std) * noise, -1, 1)
    q_next = np.min([np_critic_i(tp, i, b["next_obs"], a_next, cfg)[0] for i in range(cfg.num_critics)], axis=0)
    y = b["reward"] + discount * (1 - b["done"]) * q_next
    loss, grads = 0.0, []
    for i in range(cfg.num_critics):
        q, (p, cache) = np_critic_i(cp, i, b["obs"], b["action"], cfg)
        loss += np.mean((q - y) ** 2)
        grads.append(np_mlp_backward(p, cache, (2 * (q - y) / len(y))[:, None], cfg.layer_norm))
    stacked = jax.tree.map(lambda *xs: np.stack(xs), *grads)
    return loss, {"params": {"ensemble": {"mlp": stacked}}}


def np_weights(cp, pp, b, noise, lam, cfg):
    """AWAC weights (constants of the policy loss) and the advantages."""
    mean, log_std, _ = np_policy(pp, b["obs"], cfg)

    def q_min(a):
        return np.min([np_critic_i(cp, i, b["obs"], a, cfg)[0] for i in range(cfg.num_critics)], axis=0)

    v = np.mean([q_min(np.clip(mean + np.exp(log_std) * n, -1, 1)) for n in noise], axis=0)
    adv = q_min(b["action"]) - v
    if cfg.weighting == "softmax":
        e = np.exp(adv / lam - np.max(adv / lam))
        return len(adv) * e / e.sum(), adv
    return np.minimum(np.exp(adv / lam), cfg.max_weight), adv


def np_policy_loss(pp, b, w, cfg):
    mean, log_std, (cache, sig) = np_policy(pp, b["obs"], cfg)
    std = np.exp(log_std)
    z = (b["action"] - mean) / std
    logp = np.sum(-0.5 * z**2 - log_std - 0.5 * math.log(2 * math.pi), -1)
    loss = -np.mean(logp * w)
    dlogp = -w / len(w)
    dmean = dlogp[:, None] * z / std
    g = np_mlp_backward(pp["params"]["mlp"], cache, dmean * (1 - mean**2), cfg.policy_layer_norm)
    dlog_std = np.sum(dlogp[:, None] * (z**2 - 1), 0)
    g_log_std = dlog_std * (cfg.log_std_max - cfg.log_std_min) * sig * (1 - sig)
    return loss, {"params": {"mlp": g, "log_std": g_log_std}}


def np_adam(p, g, m, v, count, lr, wd):
    g = g + wd * p
    m = ADAM_B1 * m + (1 - ADAM_B1) * g
    v = ADAM_B2 * v + (1 - ADAM_B2) * g**2
    m_hat, v_hat = m / (1 - ADAM_B1**count), v / (1 - ADAM_B2**count)
    return p - lr * m_hat / (np.sqrt(v_hat) + ADAM_EPS), m, v


def np_update(ref, b, key, hp, cfg):
    """One AWAC update of the reference state (dict of NumPy trees), noise from ``key`` the way
    awac.update draws it (the only shared code: jax.random, for identical samples)."""
    k_critic, k_policy = jax.random.split(key)
    noise_c = np.asarray(jax.random.normal(k_critic, (B, ACT), jnp.float64))
    noise_p = np.asarray(jax.random.normal(k_policy, (cfg.value_samples, B, ACT), jnp.float64))
    c_loss, c_grad = np_critic_loss(ref["critic"], ref["target"], ref["policy"], b, noise_c, hp["discount"], cfg)
    w, _ = np_weights(ref["critic"], ref["policy"], b, noise_p, hp["lam"], cfg)
    p_loss, p_grad = np_policy_loss(ref["policy"], b, w, cfg)
    count = ref["count"] + 1
    new = {"count": count}

    def is_leaf(x):
        return isinstance(x, tuple)

    for name, grad, lr, wd in (
        ("critic", c_grad, hp["critic_lr"], 0.0),
        ("policy", p_grad, hp["actor_lr"], hp["policy_weight_decay"]),
    ):
        out = jax.tree.map(lambda p, g, m, v: np_adam(p, g, m, v, count, lr, wd), ref[name], grad, ref[name + "_m"],
                           ref[name + "_v"])
        new[name] = jax.tree.map(lambda t: t[0], out, is_leaf=is_leaf)
        new[name + "_m"] = jax.tree.map(lambda t: t[1], out, is_leaf=is_leaf)
        new[name + "_v"] = jax.tree.map(lambda t: t[2], out, is_leaf=is_leaf)
    tau = hp["tau"]
    new["target"] = jax.tree.map(lambda t, o: (1 - tau) * t + tau * o, ref["target"], new["critic"])
    return new, c_loss, p_loss, c_grad, p_grad, w


# --------------------------------------------------------------------------- fixtures


def make_batch(seed, dtype=np.float32, n=B):
    """A random batch, drawn on the host (no program to compile)."""
    rng = np.random.default_rng(seed)
    batch = {
        "obs": rng.standard_normal((n, OBS)),
        "action": np.tanh(1.5 * rng.standard_normal((n, ACT))),
        "reward": 3.0 * rng.standard_normal(n),
        "next_obs": rng.standard_normal((n, OBS)),
        "done": rng.uniform(size=n) < 0.3,
    }
    return {k: jnp.asarray(v.astype(dtype)) for k, v in batch.items()}


def noisy(tree, rng, scale):
    """Every leaf of ``tree`` plus scale * N(0, 1), drawn on the host from ``rng``."""
    return jax.tree.map(lambda x: jnp.asarray(np.asarray(x) + (scale * rng.standard_normal(x.shape)).astype(x.dtype)),
                        tree)


def cast(tree, dtype):
    """The floating leaves of ``tree`` as ``dtype``, converted on the host."""
    return jax.tree.map(lambda x: jnp.asarray(np.asarray(x, dtype)) if jnp.issubdtype(x.dtype, jnp.floating) else x,
                        tree)


@functools.lru_cache(maxsize=None)
def fresh_state(cfg):
    """``awac.init`` in float32 (as a run's), one compile per config whatever the tests' dtype."""
    with jax.enable_x64(False):
        return jit_init(jax.random.key(0), OBS, ACT, cfg)


def perturbed_state(seed, cfg, dtype=np.float32):
    """A learner whose parameters are all O(1) random (so every path carries gradient) and whose
    target critic differs from the online one."""
    rng = np.random.default_rng(seed)
    state = fresh_state(cfg)
    critic = noisy(state.critic_params, rng, 0.5)
    state = state.replace(policy_params=noisy(state.policy_params, rng, 0.5), critic_params=critic,
                          target_critic_params=noisy(critic, rng, 0.1))
    return cast(state, dtype)


def to_ref(state):
    return {
        "policy": np_tree(state.policy_params),
        "critic": np_tree(state.critic_params),
        "target": np_tree(state.target_critic_params),
        "policy_m": np_tree(state.policy_opt_state.mu),
        "policy_v": np_tree(state.policy_opt_state.nu),
        "critic_m": np_tree(state.critic_opt_state.mu),
        "critic_v": np_tree(state.critic_opt_state.nu),
        "count": int(state.policy_opt_state.count),
    }


def assert_trees_close(a, b, rtol, atol, what):
    la, ta = jax.tree.flatten_with_path(a)
    lb, tb = jax.tree.flatten(b)
    assert ta == tb or len(la) == len(lb), what
    for (path, x), y in zip(la, lb):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=rtol, atol=atol,
                                   err_msg=f"{what} {jax.tree_util.keystr(path)}")


HP_TEST = dict(lam=0.1, actor_lr=1e-2, critic_lr=2e-2, discount=0.9, tau=0.1, policy_weight_decay=1e-2)


# --------------------------------------------------------------------------- (a) reference


@pytest.mark.parametrize("name", list(CFGS))
def test_matches_numpy_reference_float64(name):
    cfg = CFGS[name]
    with jax.enable_x64(True):
        hp = awac.AWACHparams.create(**HP_TEST, dtype=jnp.float64)
        state = perturbed_state(1, cfg, jnp.float64)
        batch = make_batch(2, jnp.float64)
        b_np = np_tree(batch)
        ref = to_ref(state)
        keys = jax.random.split(jax.random.key(3), 2)

        # Loss values and gradients of the pure loss functions against the hand-written backprop.
        k_critic, k_policy = jax.random.split(keys[0])
        c_args = (state.target_critic_params, state.policy_params, networks.as_batch(batch), k_critic, hp, cfg)
        c_fn = jax.jit(jax.value_and_grad(awac.critic_loss, has_aux=True), static_argnums=6)
        (c_loss, _), c_grad = c_fn(state.critic_params, *c_args)
        p_args = (state.critic_params, networks.as_batch(batch), k_policy, hp, cfg)
        p_fn = jax.jit(jax.value_and_grad(awac.policy_loss, has_aux=True), static_argnums=5)
        (p_loss, p_aux), p_grad = p_fn(state.policy_params, *p_args)

        _, ref_c_loss, ref_p_loss, ref_c_grad, ref_p_grad, ref_w = np_update(ref, b_np, keys[0], HP_TEST, cfg)
        np.testing.assert_allclose(c_loss, ref_c_loss, rtol=1e-10)
        np.testing.assert_allclose(p_loss, ref_p_loss, rtol=1e-10)
        np.testing.assert_allclose(p_aux.weight_max, ref_w.max(), rtol=1e-10)
        assert_trees_close(c_grad, ref_c_grad, 1e-8, 1e-11, "critic grad")
        assert_trees_close(p_grad, ref_p_grad, 1e-8, 1e-11, "policy grad")
        if cfg.weighting == "clip":
            assert np.any(ref_w == cfg.max_weight) and np.any(ref_w < cfg.max_weight), "clip path not exercised"
        else:
            assert ref_w.max() > 2.0, "weights too uniform to test the weighting"

        # Two full updates (the second one uses non-trivial Adam moments).
        for k in keys:
            state, metrics = jit_update(state, batch, k, hp, cfg)
            ref, ref_c_loss, ref_p_loss, *_ = np_update(ref, b_np, k, HP_TEST, cfg)
            np.testing.assert_allclose(metrics.critic_loss, ref_c_loss, rtol=1e-10)
            np.testing.assert_allclose(metrics.policy_loss, ref_p_loss, rtol=1e-10)
            assert bool(metrics.finite)
            assert_trees_close(state.policy_params, ref["policy"], 1e-9, 1e-12, "policy params")
            assert_trees_close(state.critic_params, ref["critic"], 1e-9, 1e-12, "critic params")
            assert_trees_close(state.target_critic_params, ref["target"], 1e-9, 1e-12, "target params")
            assert_trees_close(state.policy_opt_state.nu, ref["policy_v"], 1e-9, 1e-18, "policy adam nu")
        assert int(state.step) == 2


def test_numpy_reference_gradients_by_finite_differences():
    """The hand-written backprop of the reference is itself right (central differences)."""
    cfg, h = CFGS["softmax"], 1e-6
    with jax.enable_x64(True):
        state = perturbed_state(4, cfg, jnp.float64)
        b = np_tree(make_batch(5, jnp.float64))
    ref = to_ref(state)
    rng = np.random.default_rng(0)
    noise_c = rng.normal(size=(B, ACT))
    w, _ = np_weights(ref["critic"], ref["policy"], b, rng.normal(size=(1, B, ACT)), 0.1, cfg)

    def c_fn(cp):
        return np_critic_loss(cp, ref["target"], ref["policy"], b, noise_c, 0.9, cfg)

    def p_fn(pp):
        return np_policy_loss(pp, b, w, cfg)  # weights held fixed, as stop_gradient does

    for fn, params in ((c_fn, ref["critic"]), (p_fn, ref["policy"])):
        _, grad = fn(params)
        leaves, treedef = jax.tree.flatten(params)
        grad_leaves = treedef.flatten_up_to(grad)
        for li, leaf in enumerate(leaves):
            idx = tuple(rng.integers(0, s) for s in leaf.shape)
            def at(delta):
                new = [x.copy() for x in leaves]
                new[li][idx] += delta
                return fn(treedef.unflatten(new))[0]
            fd = (at(h) - at(-h)) / (2 * h)
            np.testing.assert_allclose(grad_leaves[li][idx], fd, rtol=1e-5, atol=1e-8)


def test_float32_losses_match_float64_reference():
    cfg = CFGS["softmax"]
    hp = awac.AWACHparams.create(**HP_TEST)
    state = perturbed_state(6, cfg)
    batch = make_batch(7)
    key = jax.random.key(8)
    _, metrics = jit_update(state, batch, key, hp, cfg)

    ref = to_ref(state)
    b = np_tree(batch)
    k_critic, k_policy = jax.random.split(key)
    noise_c = np.asarray(jax.random.normal(k_critic, (B, ACT)), np.float64)
    noise_p = np.asarray(jax.random.normal(k_policy, (1, B, ACT)), np.float64)
    c_loss, _ = np_critic_loss(ref["critic"], ref["target"], ref["policy"], b, noise_c, HP_TEST["discount"], cfg)
    w, adv = np_weights(ref["critic"], ref["policy"], b, noise_p, HP_TEST["lam"], cfg)
    p_loss, _ = np_policy_loss(ref["policy"], b, w, cfg)
    np.testing.assert_allclose(metrics.critic_loss, c_loss, rtol=1e-4)
    np.testing.assert_allclose(metrics.policy_loss, p_loss, rtol=1e-4)
    np.testing.assert_allclose(metrics.advantage_mean, adv.mean(), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(metrics.weight_max, w.max(), rtol=1e-3)


# --------------------------------------------------------------------------- (b) no recompiles


def test_update_does_not_recompile_on_new_data_or_hparams():
    # jax.jit of the same function shares one cache (other tests add entries for other cfgs and
    # dtypes), so count the entries this test adds: only the first call may compile.
    cfg = dataclasses.replace(TINY, max_weight=7.0)
    f = jax.jit(awac.update, static_argnames="cfg")
    state = fresh_state(cfg)
    n0 = f._cache_size()
    s1, m1 = f(state, make_batch(1), jax.random.key(2), HP, cfg)
    assert f._cache_size() == n0 + 1
    hp2 = awac.AWACHparams.create(lam=1.0, actor_lr=1e-3, critic_lr=1e-4, discount=0.5, tau=0.5,
                                  policy_weight_decay=0.0)
    s2, m2 = f(s1, make_batch(3), jax.random.key(4), hp2, cfg)
    s3, _ = f(s2, make_batch(5), jax.random.key(6), hp2.replace(lam=jnp.float32(0.05)), cfg)
    assert f._cache_size() == n0 + 1
    assert int(s3.step) == 3


def test_hparams_are_traced_and_vmappable():
    """A sweep: two learners with different learning rates in one vmapped program."""
    cfg = TINY
    state = fresh_state(cfg)
    frozen_hp = HP.replace(actor_lr=jnp.float32(0.0), critic_lr=jnp.float32(0.0))
    hps = jax.tree.map(lambda *x: jnp.stack(x), frozen_hp, HP)
    states = jax.tree.map(lambda x: jnp.stack([x, x]), state)
    batch = make_batch(1)
    sweep = jax.jit(jax.vmap(lambda s, h: awac.update(s, batch, jax.random.key(2), h, cfg)))
    out, metrics = sweep(states, hps)
    frozen = jax.tree.map(lambda x: x[0], out.policy_params)
    moved = jax.tree.map(lambda x: x[1], out.policy_params)
    assert_trees_close(frozen, state.policy_params, 0, 0, "lr 0 keeps params")
    assert not np.allclose(moved["params"]["mlp"]["out"]["kernel"],
                           state.policy_params["params"]["mlp"]["out"]["kernel"])
    assert metrics.critic_loss.shape == (2,)


# --------------------------------------------------------------------------- (c) weighting


def test_weighting_modes():
    adv = jnp.array([-3.0, -0.5, 0.0, 0.2, 1.0, 50.0, 1e4, -1e4])
    soft = awac.advantage_weights(adv, jnp.float32(0.3), dataclasses.replace(TINY, weighting="softmax"))
    np.testing.assert_allclose(jnp.sum(soft), adv.shape[0], rtol=1e-5)
    assert bool(jnp.all(jnp.isfinite(soft)))

    cfg = dataclasses.replace(TINY, weighting="clip", max_weight=100.0)
    clip = awac.advantage_weights(adv, jnp.float32(0.3), cfg)
    assert bool(jnp.all(jnp.isfinite(clip))) and float(clip.max()) == pytest.approx(100.0, rel=1e-6)
    small = np.abs(adv) < 1.2
    np.testing.assert_allclose(clip[small], np.exp(np.asarray(adv)[small] / 0.3), rtol=1e-5)
    np.testing.assert_allclose(clip[adv > 10], 100.0, rtol=1e-6)

    with pytest.raises(ConfigError, match="learner.weighting must be one of 'softmax', 'clip', 'standardised'"):
        load_config(overrides=["learner.weighting=exp"])  # the config's choices are awac.WEIGHTINGS


# --------------------------------------------------------------------------- (d) target network


@pytest.mark.parametrize("tau", [0.0, 0.25, 1.0])
def test_target_moves_by_tau(tau):
    cfg = TINY
    state = perturbed_state(0, cfg)
    hp = HP.replace(tau=jnp.float32(tau))
    new, _ = jit_update(state, make_batch(1), jax.random.key(2), hp, cfg)
    expected = jax.tree.map(lambda t, o: (1 - tau) * t + tau * o, state.target_critic_params, new.critic_params)
    assert_trees_close(new.target_critic_params, expected, 1e-6, 1e-7, "target")
    if tau == 0.0:
        assert_trees_close(new.target_critic_params, state.target_critic_params, 0, 0, "frozen target")


# --------------------------------------------------------------------------- acting and NaN flag


def test_actions_and_finite_flag():
    cfg = TINY
    state = perturbed_state(0, cfg)
    obs = make_batch(1, n=64)["obs"]
    det = awac.act(state, obs, jax.random.key(2), cfg, deterministic=True)
    mean, log_std = awac.policy_dist(state.policy_params, obs, cfg)
    np.testing.assert_allclose(det, mean)
    sto = jax.jit(awac.act, static_argnames="cfg")(state, obs, jax.random.key(2), cfg, jnp.array(False))
    assert sto.shape == (64, ACT) and float(jnp.abs(sto).max()) <= 1.0 and not np.allclose(sto, det)
    assert bool(jnp.all((log_std > cfg.log_std_min) & (log_std < cfg.log_std_max)))

    fresh = fresh_state(cfg)
    assert float(jnp.mean(awac.policy_dist(fresh.policy_params, obs, cfg)[1])) == pytest.approx(-3.0)

    bad = make_batch(3)
    bad["reward"] = bad["reward"].at[0].set(jnp.nan)
    _, m = jit_update(state, bad, jax.random.key(4), HP, cfg)
    assert not bool(m.finite)
