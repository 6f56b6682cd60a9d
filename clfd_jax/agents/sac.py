"""SAC-v1 (Haarnoja et al., 2018a), the learner of EARLY's public code, as pure functions.

Like ``awac``, on the shared ``networks`` and ``optim``, one function per loss (each docstring
gives its formula). As EARLY's code: a state-value network V with a Polyak target V', twin soft Q
networks without targets, a tanh-Gaussian policy with state-dependent, clamped log-std (the tanh
correction ``log(1 - a~^2 + 1e-6)``), a fixed entropy weight alpha (EARLY: 1), one a~ per state for
the V target and the policy loss. As ``awac.update``, all losses from the pre-update parameters,
then one Adam step each and Polyak on V' only. ``learner(cfg)``: EARLY's with ``early.learner=sac``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import optax
from flax import struct

from clfd_jax import config_keys
from clfd_jax.agents import networks
from clfd_jax.agents.learner import Bound
from clfd_jax.agents.networks import Params
from clfd_jax.agents.optim import ADAM, adam_step, polyak

_TANH_EPS = 1e-6  # log(1 - tanh(u)^2 + eps) in log pi: EARLY's code; bounds the correction at saturation


@dataclasses.dataclass(frozen=True, kw_only=True)
class SACConfig:
    """Static settings: they fix shapes or code paths (changing one recompiles). The critic fields
    are the ones ``networks.make_critic`` / ``networks.q_values`` build the Q's from. A declared
    field reads its ``[learner]`` or ``[sac]`` key (``learner(cfg)``); the others are SAC-v1's own
    constants."""

    SECTION = "learner"
    policy_hidden: tuple[int, ...] = config_keys.field()
    critic_hidden: tuple[int, ...] = config_keys.field()  # the Q's and V
    num_critics: int = config_keys.field()
    layer_norm: bool = config_keys.field()  # LayerNorm after every hidden Dense of the Q networks and V
    log_std_min: float = -20.0
    log_std_max: float = 2.0
    policy_reg: float = config_keys.field(section="sac")  # weight of the policy's mean^2 and log_std^2 penalties
    out_init_scale: float = 3e-3  # output Dense kernels ~ U(-scale, scale) (EARLY's init_w)


@struct.dataclass
class SACHparams:
    """Traced scalars (float32): new values never recompile; a sweep vmaps over a stack. A run's
    come from its config (``learner(cfg).hparams``); ``create`` makes one from plain numbers."""

    SECTION = "learner"
    actor_lr: jax.Array = config_keys.field(jnp.float32)
    critic_lr: jax.Array = config_keys.field(jnp.float32)  # the Q networks and V
    discount: jax.Array = config_keys.field(jnp.float32)
    tau: jax.Array = config_keys.field(jnp.float32)  # Polyak rate of V'
    alpha: jax.Array = config_keys.field(jnp.float32, section="sac")  # entropy weight

    @classmethod
    def create(cls, *, actor_lr: float, critic_lr: float, discount: float, tau: float, alpha: float) -> SACHparams:
        values = dict(actor_lr=actor_lr, critic_lr=critic_lr, discount=discount, tau=tau, alpha=alpha)
        return cls(**{k: jnp.asarray(v, jnp.float32) for k, v in values.items()})


@struct.dataclass
class SACState:
    policy_params: Params
    critic_params: Params  # the Q ensemble
    value_params: Params
    target_value_params: Params
    policy_opt_state: optax.OptState
    critic_opt_state: optax.OptState
    value_opt_state: optax.OptState
    step: jax.Array  # () int32


@struct.dataclass
class SACMetrics:
    critic_loss: jax.Array  # Q losses summed over the critics
    value_loss: jax.Array
    policy_loss: jax.Array
    q_mean: jax.Array  # mean over critics and batch of Q_i(s, a)
    q_target_mean: jax.Array
    v_mean: jax.Array
    v_target_mean: jax.Array
    log_prob_mean: jax.Array  # mean log pi(a~|s)
    log_std_mean: jax.Array
    critic_grad_norm: jax.Array
    value_grad_norm: jax.Array
    policy_grad_norm: jax.Array
    finite: jax.Array  # () bool: losses and gradient norms all finite


# --------------------------------------------------------------------------- networks


def _policy_net(cfg: SACConfig, action_size: int) -> networks.MLP:
    return networks.MLP(cfg.policy_hidden, 2 * action_size, False, cfg.out_init_scale)


def _value_net(cfg: SACConfig) -> networks.MLP:
    return networks.MLP(cfg.critic_hidden, 1, cfg.layer_norm, cfg.out_init_scale)


def policy_dist(policy_params: Params, obs: jax.Array, cfg: SACConfig) -> tuple[jax.Array, jax.Array]:
    """(mean, log_std) [..., A] of the Gaussian before the tanh, log_std clamped."""
    action_size = policy_params["params"]["out"]["bias"].shape[-1] // 2
    out = _policy_net(cfg, action_size).apply(policy_params, obs)
    mean, log_std = out[..., :action_size], out[..., action_size:]
    return mean, jnp.clip(log_std, cfg.log_std_min, cfg.log_std_max)


def tanh_log_prob(mean: jax.Array, log_std: jax.Array, u: jax.Array) -> jax.Array:
    """log pi(tanh(u)) = log N(u; mean, std^2) - sum_j log(1 - tanh(u_j)^2 + 1e-6), [...]."""
    correction = jnp.sum(jnp.log(1.0 - jnp.tanh(u) ** 2 + _TANH_EPS), axis=-1)
    return networks.log_prob(mean, log_std, u) - correction


def sample(
    policy_params: Params, obs: jax.Array, key: jax.Array, cfg: SACConfig
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """(a~, log pi(a~|s), mean, log_std) with a~ = tanh(mean + std * N(0, 1)), differentiable in
    the policy parameters (reparameterised)."""
    mean, log_std = policy_dist(policy_params, obs, cfg)
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape, mean.dtype)
    return jnp.tanh(u), tanh_log_prob(mean, log_std, u), mean, log_std


def value(value_params: Params, obs: jax.Array, cfg: SACConfig) -> jax.Array:
    """V(obs), [...]."""
    return _value_net(cfg).apply(value_params, obs)[..., 0]


def init(key: jax.Array, obs_size: int, action_size: int, cfg: SACConfig) -> SACState:
    k_policy, k_critic, k_value = jax.random.split(key, 3)
    obs = jnp.zeros((1, obs_size), jnp.float32)
    action = jnp.zeros((1, action_size), jnp.float32)
    policy_params = _policy_net(cfg, action_size).init(k_policy, obs)
    critic_params = networks.make_critic(cfg).init(k_critic, obs, action)
    value_params = _value_net(cfg).init(k_value, obs)
    return SACState(
        policy_params=policy_params, critic_params=critic_params, value_params=value_params,
        target_value_params=jax.tree.map(jnp.copy, value_params),
        policy_opt_state=ADAM.init(policy_params), critic_opt_state=ADAM.init(critic_params),
        value_opt_state=ADAM.init(value_params), step=jnp.zeros((), jnp.int32),
    )


# --------------------------------------------------------------------------- losses


def td_target(target_value_params: Params, batch: networks.Batch, hp: SACHparams, cfg: SACConfig) -> jax.Array:
    """y = r + discount * (1 - done) * V'(s'), a constant [B]."""
    next_v = value(target_value_params, batch.next_obs, cfg)
    return jax.lax.stop_gradient(batch.reward + hp.discount * (1.0 - batch.done.astype(next_v.dtype)) * next_v)


def td_error(state: SACState, batch, key: jax.Array, hp: SACHparams, cfg: SACConfig) -> jax.Array:
    """|td_target - min_i Q_i(s, a)| [B] (EARLY's uncertainty, as its code computes it); ``key`` is
    unused (the target is deterministic)."""
    del key
    batch = networks.as_batch(batch)
    q = jnp.min(networks.q_values(state.critic_params, batch.obs, batch.action, cfg), axis=0)
    return jnp.abs(td_target(state.target_value_params, batch, hp, cfg) - q)


def critic_loss(critic_params, target_value_params, batch, hp, cfg):
    """Sum over the Q networks of the batch-mean squared error against ``td_target``."""
    target = td_target(target_value_params, batch, hp, cfg)
    q = networks.q_values(critic_params, batch.obs, batch.action, cfg)  # [n, B]
    return jnp.sum(jnp.mean((q - target) ** 2, axis=-1)), (jnp.mean(q), jnp.mean(target))


def policy_loss(policy_params, critic_params, obs, key, hp, cfg):
    """mean_B(alpha log pi(a~|s) - min_i Q_i(s, a~)) + policy_reg * (mean mean^2 + mean log_std^2).
    Aux: the V target min_i Q_i(s, a~) - alpha log pi(a~|s) [B] (a constant), mean log pi, mean log_std."""
    action, logp, mean, log_std = sample(policy_params, obs, key, cfg)
    q = jnp.min(networks.q_values(critic_params, obs, action, cfg), axis=0)
    reg = cfg.policy_reg * (jnp.mean(mean**2) + jnp.mean(log_std**2))
    v_target = jax.lax.stop_gradient(q - hp.alpha * logp)
    return jnp.mean(hp.alpha * logp - q) + reg, (v_target, jnp.mean(logp), jnp.mean(log_std))


def value_loss(value_params, obs, v_target, cfg):
    """mean_B (V(s) - v_target)^2; aux: mean V(s)."""
    v = value(value_params, obs, cfg)
    return jnp.mean((v - v_target) ** 2), jnp.mean(v)


# --------------------------------------------------------------------------- update


def update(
    state: SACState, batch, is_demo: jax.Array, key: jax.Array, hp: SACHparams, cfg: SACConfig
) -> tuple[SACState, SACMetrics]:
    """One update: the Q, policy and V losses from the current parameters (``key`` draws a~), one
    Adam step each, then Polyak on V'. ``is_demo`` is unused (SAC treats D's rows like R's)."""
    del is_demo
    batch = networks.as_batch(batch)
    (c_loss, (q_mean, q_target_mean)), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(
        state.critic_params, state.target_value_params, batch, hp, cfg
    )
    (p_loss, (v_target, logp_mean, log_std_mean)), p_grads = jax.value_and_grad(policy_loss, has_aux=True)(
        state.policy_params, state.critic_params, batch.obs, key, hp, cfg
    )
    (v_loss, v_mean), v_grads = jax.value_and_grad(value_loss, has_aux=True)(
        state.value_params, batch.obs, v_target, cfg
    )
    critic_params, critic_opt = adam_step(state.critic_params, c_grads, state.critic_opt_state, hp.critic_lr, None)
    policy_params, policy_opt = adam_step(state.policy_params, p_grads, state.policy_opt_state, hp.actor_lr, None)
    value_params, value_opt = adam_step(state.value_params, v_grads, state.value_opt_state, hp.critic_lr, None)
    new = SACState(
        policy_params=policy_params, critic_params=critic_params, value_params=value_params,
        target_value_params=polyak(state.target_value_params, value_params, hp.tau),
        policy_opt_state=policy_opt, critic_opt_state=critic_opt, value_opt_state=value_opt, step=state.step + 1,
    )
    c_norm, v_norm, p_norm = optax.tree.norm(c_grads), optax.tree.norm(v_grads), optax.tree.norm(p_grads)
    metrics = SACMetrics(
        critic_loss=c_loss, value_loss=v_loss, policy_loss=p_loss, q_mean=q_mean, q_target_mean=q_target_mean,
        v_mean=v_mean, v_target_mean=jnp.mean(v_target),
        log_prob_mean=logp_mean, log_std_mean=log_std_mean,
        critic_grad_norm=c_norm, value_grad_norm=v_norm, policy_grad_norm=p_norm,
        finite=jnp.all(jnp.isfinite(jnp.stack([c_loss, v_loss, p_loss, c_norm, v_norm, p_norm]))),
    )
    return new, metrics


# --------------------------------------------------------------------------- acting


def act(
    state: SACState, obs: jax.Array, key: jax.Array, cfg: SACConfig, deterministic: bool | jax.Array = False
) -> jax.Array:
    """tanh(mean) if ``deterministic`` (may be traced), else a~ = tanh(mean + std * N(0, 1))."""
    action, _, mean, _ = sample(state.policy_params, obs, key, cfg)
    return jnp.where(deterministic, jnp.tanh(mean), action)


# --------------------------------------------------------------------------- the learner of a run


KEYS = config_keys.keys(SACConfig, SACHparams)  # the config keys SAC reads
TRACED = config_keys.keys(SACHparams)  # the traced ones (sweepable)
# What to change when its losses become NaN/inf (``Learner.divergence_advice``): smaller steps, or a
# smaller entropy weight alpha (the log pi terms of the V target and the policy loss scale with it).
DIVERGENCE_ADVICE = "lower learner.actor_lr / learner.critic_lr or sac.alpha"


def learner(cfg) -> Bound:
    """SAC-v1 with the run's shared ``[learner]`` settings (Q and V networks = ``critic_hidden``, both
    at ``critic_lr``; AWAC's lam, weighting, max_weight, policy_weight_decay do not apply) and
    ``[sac]``: the learner of ``early.learner=sac``."""
    return Bound(init, update, act, td_error, config_keys.from_config(SACConfig, cfg),
                 config_keys.from_config(SACHparams, cfg),
                 SACMetrics, DIVERGENCE_ADVICE)
