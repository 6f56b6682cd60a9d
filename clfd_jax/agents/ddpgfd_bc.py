"""DDPGfD-BC (Nair et al., 2018): DDPG with a Q-filtered behaviour-cloning term on demo rows.

Pure functions, like ``awac``, on the shared ``networks`` and ``optim``, one per loss (each
docstring gives its formula): a deterministic ``tanh(MLP(s))`` actor, ``learner.num_critics``
critics, Polyak-averaged target actor and critics, both losses from the pre-update parameters.
From Nair et al.'s code (HER baselines): the TD target's clip (``clip_return``; unbounded by
default), the action penalty ``action_l2`` scaled by the Q term's weight, ``random_eps`` uniform
exploration actions. Q is the min over the critics everywhere (as the AWAC learner; Nair et al.
had one critic). ``learner(cfg)``: the ``Learner`` of method ddpgfd_bc.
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


@dataclasses.dataclass(frozen=True, kw_only=True)
class DDPGfDBCAgentConfig:
    """Static settings: they fix shapes or code paths (changing one recompiles). A declared field
    reads its ``[learner]`` or ``[ddpgfd_bc]`` key (``learner(cfg)``)."""

    SECTION = "learner"
    policy_hidden: tuple[int, ...] = config_keys.field()  # the actor's
    critic_hidden: tuple[int, ...] = config_keys.field()
    num_critics: int = config_keys.field()
    layer_norm: bool = config_keys.field()  # the critics'
    # Gaussian action noise of training roll-outs
    exploration_std: float = config_keys.field(section="ddpgfd_bc")
    # probability that a training roll-out action is uniform in [-1, 1]^A
    random_eps: float = config_keys.field(section="ddpgfd_bc")
    out_init_scale: float = 3e-3  # output Dense kernels ~ U(-scale, scale)


@struct.dataclass
class DDPGfDBCHparams:
    """Traced scalars (float32): new values never recompile; a sweep vmaps over a stack. A run's
    come from its config (``learner(cfg).hparams``)."""

    SECTION = "learner"
    actor_lr: jax.Array = config_keys.field(jnp.float32)
    critic_lr: jax.Array = config_keys.field(jnp.float32)
    discount: jax.Array = config_keys.field(jnp.float32)
    tau: jax.Array = config_keys.field(jnp.float32)  # Polyak rate of both targets
    lambda1: jax.Array = config_keys.field(jnp.float32, section="ddpgfd_bc")  # weight of the actor loss's Q term
    # weight of the action penalty, relative to lambda1
    action_l2: jax.Array = config_keys.field(jnp.float32, section="ddpgfd_bc")
    # TD targets are clipped to [target_low, target_high]; -inf / inf: no clip
    target_low: jax.Array = config_keys.field(jnp.float32, section="ddpgfd_bc")
    target_high: jax.Array = config_keys.field(jnp.float32, section="ddpgfd_bc")


@struct.dataclass
class DDPGfDBCState:
    actor_params: Params
    critic_params: Params
    target_actor_params: Params
    target_critic_params: Params
    actor_opt_state: optax.OptState
    critic_opt_state: optax.OptState
    step: jax.Array  # () int32


@struct.dataclass
class DDPGfDBCMetrics:
    critic_loss: jax.Array
    actor_loss: jax.Array
    q_mean: jax.Array  # mean over critics and batch of Q_i(s, a)
    q_target_mean: jax.Array
    q_pi_mean: jax.Array  # mean of Q(s, pi(s))
    bc_loss: jax.Array  # lambda2 * sum of the filtered squared errors
    q_filter_rate: jax.Array  # share of demo rows the Q-filter keeps
    critic_grad_norm: jax.Array
    actor_grad_norm: jax.Array
    finite: jax.Array  # () bool: losses and gradient norms all finite


def _actor(cfg: DDPGfDBCAgentConfig, action_size: int) -> networks.MLP:
    return networks.MLP(cfg.policy_hidden, action_size, False, cfg.out_init_scale)


def policy(actor_params: Params, obs: jax.Array, cfg: DDPGfDBCAgentConfig) -> jax.Array:
    """pi(obs) = tanh(MLP(obs)), [..., A]."""
    action_size = actor_params["params"]["out"]["bias"].shape[-1]
    return jnp.tanh(_actor(cfg, action_size).apply(actor_params, obs))


def min_q(critic_params: Params, obs: jax.Array, action: jax.Array, cfg: DDPGfDBCAgentConfig) -> jax.Array:
    """min_i Q_i(obs, action), [...]."""
    return jnp.min(networks.q_values(critic_params, obs, action, cfg), axis=0)


def init(key: jax.Array, obs_size: int, action_size: int, cfg: DDPGfDBCAgentConfig) -> DDPGfDBCState:
    k_actor, k_critic = jax.random.split(key)
    obs = jnp.zeros((1, obs_size), jnp.float32)
    action = jnp.zeros((1, action_size), jnp.float32)
    actor_params = _actor(cfg, action_size).init(k_actor, obs)
    critic_params = networks.make_critic(cfg).init(k_critic, obs, action)
    return DDPGfDBCState(
        actor_params=actor_params, critic_params=critic_params,
        target_actor_params=jax.tree.map(jnp.copy, actor_params),
        target_critic_params=jax.tree.map(jnp.copy, critic_params),
        actor_opt_state=ADAM.init(actor_params), critic_opt_state=ADAM.init(critic_params),
        step=jnp.zeros((), jnp.int32),
    )


def td_target(target_actor_params, target_critic_params, batch, hp, cfg):
    """y = r + discount * (1 - done) * min_i Q_target_i(s', pi_target(s')) clipped to
    [target_low, target_high], a constant [B]."""
    next_q = min_q(target_critic_params, batch.next_obs, policy(target_actor_params, batch.next_obs, cfg), cfg)
    y = batch.reward + hp.discount * (1.0 - batch.done.astype(next_q.dtype)) * next_q
    return jax.lax.stop_gradient(jnp.clip(y, hp.target_low, hp.target_high))


def critic_loss(critic_params, target_actor_params, target_critic_params, batch, hp, cfg):
    """Sum over critics of the batch-mean squared TD error against ``td_target``."""
    target = td_target(target_actor_params, target_critic_params, batch, hp, cfg)
    q = networks.q_values(critic_params, batch.obs, batch.action, cfg)  # [n, B]
    return jnp.sum(jnp.mean((q - target) ** 2, axis=-1)), (jnp.mean(q), jnp.mean(target))


def td_error(state: DDPGfDBCState, batch, key: jax.Array, hp: DDPGfDBCHparams, cfg: DDPGfDBCAgentConfig) -> jax.Array:
    """|td_target - min_i Q_i(s, a)| [B]; ``key`` is unused (the target is deterministic)."""
    del key
    batch = networks.as_batch(batch)
    target = td_target(state.target_actor_params, state.target_critic_params, batch, hp, cfg)
    return jnp.abs(target - min_q(state.critic_params, batch.obs, batch.action, cfg))


def q_filter(q_data: jax.Array, q_pi: jax.Array, is_demo: jax.Array) -> jax.Array:
    """m_i = 1[Q(s_i, a_i) > Q(s_i, pi(s_i))] on demo rows, 0 elsewhere (float, [B])."""
    return (is_demo & (q_data > q_pi)).astype(q_data.dtype)


def bc_loss(pi: jax.Array, action: jax.Array, mask: jax.Array, is_demo: jax.Array) -> jax.Array:
    """lambda2 * sum_i m_i ||pi(s_i) - a_i||^2 with lambda2 = 1 / N_D (N_D = demo rows, at least 1)."""
    n_demo = jnp.maximum(jnp.sum(is_demo), 1).astype(pi.dtype)
    return jnp.sum(mask * jnp.sum((pi - action) ** 2, axis=-1)) / n_demo


def actor_loss(actor_params, critic_params, batch, is_demo, hp, cfg):
    """-lambda1 * mean_B Q(s, pi(s)) + lambda1 * action_l2 * mean_{B, A} pi(s)^2 + the Q-filtered
    BC term (filter and Q's are constants except through pi)."""
    pi = policy(actor_params, batch.obs, cfg)
    q_pi = min_q(critic_params, batch.obs, pi, cfg)
    q_data = min_q(critic_params, batch.obs, batch.action, cfg)
    mask = jax.lax.stop_gradient(q_filter(q_data, q_pi, is_demo))
    bc = bc_loss(pi, batch.action, mask, is_demo)
    keep_rate = jnp.sum(mask) / jnp.maximum(jnp.sum(is_demo), 1)
    loss = -hp.lambda1 * jnp.mean(q_pi) + hp.lambda1 * hp.action_l2 * jnp.mean(pi**2) + bc
    return loss, (jnp.mean(q_pi), bc, keep_rate)


def update(
    state: DDPGfDBCState, batch, is_demo: jax.Array, key: jax.Array, hp: DDPGfDBCHparams, cfg: DDPGfDBCAgentConfig
) -> tuple[DDPGfDBCState, DDPGfDBCMetrics]:
    """One update: both losses from the current parameters, one Adam step each, then Polyak on
    both targets. ``key`` is unused (DDPG's update is deterministic) and kept for the seam."""
    del key
    batch = networks.as_batch(batch)
    (c_loss, (q_mean, q_target_mean)), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(
        state.critic_params, state.target_actor_params, state.target_critic_params, batch, hp, cfg
    )
    (a_loss, (q_pi_mean, bc, keep_rate)), a_grads = jax.value_and_grad(actor_loss, has_aux=True)(
        state.actor_params, state.critic_params, batch, is_demo, hp, cfg
    )
    critic_params, critic_opt = adam_step(state.critic_params, c_grads, state.critic_opt_state, hp.critic_lr, None)
    actor_params, actor_opt = adam_step(state.actor_params, a_grads, state.actor_opt_state, hp.actor_lr, None)
    new = DDPGfDBCState(
        actor_params=actor_params, critic_params=critic_params,
        target_actor_params=polyak(state.target_actor_params, actor_params, hp.tau),
        target_critic_params=polyak(state.target_critic_params, critic_params, hp.tau),
        actor_opt_state=actor_opt, critic_opt_state=critic_opt, step=state.step + 1,
    )
    c_norm, a_norm = optax.tree.norm(c_grads), optax.tree.norm(a_grads)
    metrics = DDPGfDBCMetrics(
        critic_loss=c_loss, actor_loss=a_loss, q_mean=q_mean, q_target_mean=q_target_mean, q_pi_mean=q_pi_mean,
        bc_loss=bc, q_filter_rate=keep_rate, critic_grad_norm=c_norm, actor_grad_norm=a_norm,
        finite=jnp.all(jnp.isfinite(jnp.stack([c_loss, a_loss, c_norm, a_norm]))),
    )
    return new, metrics


def _gaussian_noise(pi: jax.Array, key: jax.Array, cfg: DDPGfDBCAgentConfig) -> jax.Array:
    """pi + N(0, exploration_std^2) clipped to [-1, 1]."""
    return jnp.clip(pi + cfg.exploration_std * jax.random.normal(key, pi.shape, pi.dtype), -1.0, 1.0)


def act(
    state: DDPGfDBCState, obs: jax.Array, key: jax.Array, cfg: DDPGfDBCAgentConfig,
    deterministic: bool | jax.Array = False,
) -> jax.Array:
    """pi(obs) if ``deterministic`` (may be traced), else pi(obs) + N(0, exploration_std^2) clipped, each
    action [..., A] uniform in [-1, 1]^A instead with probability ``random_eps``. ``random_eps`` is static:
    at 0 the key draws the Gaussian noise alone, otherwise it is split three ways."""
    pi = policy(state.actor_params, obs, cfg)
    if cfg.random_eps > 0:
        k_noise, k_pick, k_uniform = jax.random.split(key, 3)
        pick = jax.random.bernoulli(k_pick, cfg.random_eps, pi.shape[:-1])[..., None]
        uniform = jax.random.uniform(k_uniform, pi.shape, pi.dtype, -1.0, 1.0)
        explore = jnp.where(pick, uniform, _gaussian_noise(pi, k_noise, cfg))
    else:
        explore = _gaussian_noise(pi, key, cfg)
    return jnp.where(deterministic, pi, explore)


# --------------------------------------------------------------------------- the learner of a run


KEYS = config_keys.keys(DDPGfDBCAgentConfig, DDPGfDBCHparams)  # the config keys DDPGfD-BC reads
TRACED = config_keys.keys(DDPGfDBCHparams)  # the traced ones (sweepable)
# What to change when its losses become NaN/inf (``Learner.divergence_advice``): smaller steps, or
# TD targets clipped to the task's return range, which bounds what the critics can chase.
DIVERGENCE_ADVICE = ("lower learner.actor_lr / learner.critic_lr or clip the TD targets to the task's return range "
                     "(ddpgfd_bc.target_low / ddpgfd_bc.target_high)")


def learner(cfg) -> Bound:
    """DDPGfD-BC with the run's shared ``[learner]`` settings (actor = ``policy_hidden``; AWAC's lam,
    weighting, max_weight, policy_weight_decay do not apply) and ``[ddpgfd_bc]``: the learner of
    method ddpgfd_bc."""
    bounds = {"target_low": cfg.ddpgfd_bc.target_low, "target_high": cfg.ddpgfd_bc.target_high}
    unbounded = {"target_low": -jnp.inf, "target_high": jnp.inf}  # null in the config: no clip
    given = {k: unbounded[k] if v is None else v for k, v in bounds.items()}  # (their order: the loader's check)
    return Bound(init, update, act, td_error, config_keys.from_config(DDPGfDBCAgentConfig, cfg),
                 config_keys.from_config(DDPGfDBCHparams, cfg, **given),
                 DDPGfDBCMetrics, DIVERGENCE_ADVICE)
