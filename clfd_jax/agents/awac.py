"""AWAC (Nair et al., 2020) with RLPD-style LayerNorm critics, as pure functions.

Read top to bottom: configuration -> networks -> losses -> update -> acting -> the ``Learner`` a
run trains (``learner(cfg)``); the MLP, critic ensemble and Adam / Polyak steps are shared with
the other learners (``networks``, ``optim``). As the AWAC reference code (rlkit ``AWACTrainer``,
``GaussianPolicy``): a plain diagonal Normal around the tanh mean (no change of variables), twin
critics with the min for the TD target and the advantage, no entropy term, both losses from the
pre-update parameters; as RLPD: LayerNorm after every hidden layer of the critic. Why softmax
weights: docs/ARCHITECTURE.md, "AWAC weights". Sampled actions are clipped to [-1, 1], the env's
action box, so the critics are only queried inside it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

from clfd_jax import config_keys
from clfd_jax.agents.learner import Bound
from clfd_jax.agents.networks import MLP, Batch, Params, as_batch, log_prob, make_critic, q_values
from clfd_jax.agents.optim import ADAM, adam_step, polyak

# How advantages become policy weights (``learner.weighting``; the config's choices are these).
WEIGHTINGS = ("softmax", "clip", "standardised")


# --------------------------------------------------------------------------- configuration


@dataclasses.dataclass(frozen=True, kw_only=True)
class AWACConfig:
    """Static settings: they fix shapes or code paths (changing one recompiles). A declared field
    reads its ``[learner]`` key (``learner(cfg)``), whose one default is the schema's; the others
    are AWAC's own constants."""

    SECTION = "learner"
    policy_hidden: tuple[int, ...] = config_keys.field()
    critic_hidden: tuple[int, ...] = config_keys.field()
    num_critics: int = config_keys.field()
    layer_norm: bool = config_keys.field()  # RLPD: LayerNorm after every hidden Dense of the critic
    policy_layer_norm: bool = False  # the AWAC policy has none
    # "softmax": softmax(A / lam) * B; "clip": min(exp(A / lam), max_weight)
    weighting: str = config_keys.field()
    max_weight: float = config_keys.field()  # cap of "clip" (unused by "softmax")
    log_std_min: float = -6.0  # log std = min + (max - min) * sigmoid(param)
    log_std_max: float = 0.0
    value_samples: int = 1  # a' ~ pi(s) samples averaged into V(s)
    out_init_scale: float = 3e-3  # output Dense kernels ~ U(-scale, scale) (rlkit init_w)
    # AWAC's offline phase: this many updates on the demo buffer alone before the first roll-out
    # (Trainer.init); the AWAC paper's code runs 25,000 on its dexterous-hand tasks
    offline_updates: int = config_keys.field()
    offline_batch_size: int | None = config_keys.field()  # None: the online batch


@struct.dataclass
class AWACHparams:
    """Traced hyperparameters: every field is a scalar array, so new values never recompile
    and a sweep is ``jax.vmap`` over a stacked ``AWACHparams``. A run's come from its config
    (``learner(cfg).hparams``); ``create`` makes one from plain numbers, every field named, as
    arrays of one dtype (a Python float would be weakly typed and recompile once)."""

    SECTION = "learner"
    lam: jax.Array = config_keys.field(jnp.float32)  # AWAC temperature lambda
    actor_lr: jax.Array = config_keys.field(jnp.float32)
    critic_lr: jax.Array = config_keys.field(jnp.float32)
    discount: jax.Array = config_keys.field(jnp.float32)
    tau: jax.Array = config_keys.field(jnp.float32)  # Polyak rate: target <- (1 - tau) target + tau online
    policy_weight_decay: jax.Array = config_keys.field(jnp.float32)  # coupled L2 on the policy (torch Adam's)

    @classmethod
    def create(
        cls, *, lam: float, actor_lr: float, critic_lr: float, discount: float, tau: float,
        policy_weight_decay: float, dtype=jnp.float32,
    ) -> AWACHparams:
        values = dict(lam=lam, actor_lr=actor_lr, critic_lr=critic_lr, discount=discount, tau=tau,
                      policy_weight_decay=policy_weight_decay)
        return cls(**{k: jnp.asarray(v, dtype) for k, v in values.items()})


# --------------------------------------------------------------------------- networks


class GaussianPolicy(nn.Module):
    """Diagonal Normal with tanh-squashed mean and state-independent log-std.

    Returns ``(mean [..., A], log_std [A])``; log_std = min + (max - min) * sigmoid(param),
    param initialised at 0 (the AWAC reference code)."""

    hidden: tuple[int, ...]
    action_size: int
    layer_norm: bool
    log_std_min: float
    log_std_max: float
    out_init_scale: float

    @nn.compact
    def __call__(self, obs):
        pre = MLP(self.hidden, self.action_size, self.layer_norm, self.out_init_scale, name="mlp")(obs)
        param = self.param("log_std", nn.initializers.zeros, (self.action_size,))
        log_std = self.log_std_min + (self.log_std_max - self.log_std_min) * jax.nn.sigmoid(param)
        return jnp.tanh(pre), log_std


def make_policy(cfg: AWACConfig, action_size: int) -> GaussianPolicy:
    return GaussianPolicy(
        cfg.policy_hidden, action_size, cfg.policy_layer_norm, cfg.log_std_min, cfg.log_std_max, cfg.out_init_scale
    )


def policy_dist(policy_params: Params, obs: jax.Array, cfg: AWACConfig) -> tuple[jax.Array, jax.Array]:
    """(mean [..., A], log_std [..., A]) of pi(.|obs)."""
    action_size = policy_params["params"]["log_std"].shape[-1]
    mean, log_std = make_policy(cfg, action_size).apply(policy_params, obs)
    return mean, jnp.broadcast_to(log_std, mean.shape)


# --------------------------------------------------------------------------- state


@struct.dataclass
class AWACState:
    policy_params: Params
    critic_params: Params
    target_critic_params: Params
    policy_opt_state: optax.OptState
    critic_opt_state: optax.OptState
    step: jax.Array  # () int32, number of updates done


def init(key: jax.Array, obs_size: int, action_size: int, cfg: AWACConfig) -> AWACState:
    """Fresh learner. No part of the state depends on hyperparameter values (learning rates are
    applied at update time)."""
    k_policy, k_critic = jax.random.split(key)
    obs = jnp.zeros((1, obs_size), jnp.float32)
    action = jnp.zeros((1, action_size), jnp.float32)
    policy_params = make_policy(cfg, action_size).init(k_policy, obs)
    critic_params = make_critic(cfg).init(k_critic, obs, action)
    return AWACState(
        policy_params=policy_params,
        critic_params=critic_params,
        target_critic_params=jax.tree.map(jnp.copy, critic_params),
        policy_opt_state=ADAM.init(policy_params),
        critic_opt_state=ADAM.init(critic_params),
        step=jnp.zeros((), jnp.int32),
    )


# --------------------------------------------------------------------------- losses


@struct.dataclass
class CriticAux:
    q_mean: jax.Array  # mean over critics and batch of Q_i(s, a)
    q_target_mean: jax.Array  # mean TD target y
    q_min: jax.Array  # [B] min_i Q_i(s, a), a constant: the policy loss's Q(s, a), not recomputed there


@struct.dataclass
class PolicyAux:
    advantage_mean: jax.Array
    advantage_std: jax.Array
    weight_max: jax.Array
    weight_ess: jax.Array  # effective sample size of the weights, of B rows
    log_prob_mean: jax.Array  # mean log pi(a|s) of the dataset actions
    log_std_mean: jax.Array


@struct.dataclass
class AWACMetrics:
    critic_loss: jax.Array
    policy_loss: jax.Array
    q_mean: jax.Array
    q_target_mean: jax.Array
    advantage_mean: jax.Array
    advantage_std: jax.Array
    weight_max: jax.Array
    weight_ess: jax.Array
    log_prob_mean: jax.Array
    log_std_mean: jax.Array
    critic_grad_norm: jax.Array
    policy_grad_norm: jax.Array
    finite: jax.Array  # () bool: losses and gradient norms all finite


def _sample_clipped(mean, log_std, noise):
    return jnp.clip(mean + jnp.exp(log_std) * noise, -1.0, 1.0)


def td_target(
    target_critic_params: Params, policy_params: Params, batch: Batch, key: jax.Array, hp: AWACHparams, cfg: AWACConfig
) -> jax.Array:
    """y = r + discount * (1 - done) * min_i Q_target_i(s', a'),  a' ~ pi(s') (noise N(0, 1) drawn
    as ``jax.random.normal(key, action.shape)``), a' clipped to [-1, 1]; a constant [B]."""
    mean, log_std = policy_dist(policy_params, batch.next_obs, cfg)
    noise = jax.random.normal(key, mean.shape, mean.dtype)
    next_action = _sample_clipped(mean, log_std, noise)
    next_q = jnp.min(q_values(target_critic_params, batch.next_obs, next_action, cfg), axis=0)
    done = batch.done.astype(next_q.dtype)
    return jax.lax.stop_gradient(batch.reward + hp.discount * (1.0 - done) * next_q)


def critic_loss(
    critic_params: Params,
    target_critic_params: Params,
    policy_params: Params,
    batch: Batch,
    key: jax.Array,
    hp: AWACHparams,
    cfg: AWACConfig,
) -> tuple[jax.Array, CriticAux]:
    """TD loss, summed over critics of the batch-mean squared error against ``td_target``."""
    target = td_target(target_critic_params, policy_params, batch, key, hp, cfg)
    q = q_values(critic_params, batch.obs, batch.action, cfg)  # [n, B]
    loss = jnp.sum(jnp.mean((q - target) ** 2, axis=-1))
    q_min = jax.lax.stop_gradient(jnp.min(q, axis=0))
    return loss, CriticAux(q_mean=jnp.mean(q), q_target_mean=jnp.mean(target), q_min=q_min)


def td_error(
    state: AWACState, batch: Batch | Mapping, key: jax.Array, hp: AWACHparams, cfg: AWACConfig
) -> jax.Array:
    """|td_target - min_i Q_i(s, a)| [B] (``key`` draws a' as in ``td_target``): EARLY's uncertainty."""
    batch = as_batch(batch)
    target = td_target(state.target_critic_params, state.policy_params, batch, key, hp, cfg)
    q = jnp.min(q_values(state.critic_params, batch.obs, batch.action, cfg), axis=0)
    return jnp.abs(target - q)


def advantage_weights(advantage: jax.Array, lam: jax.Array, cfg: AWACConfig) -> jax.Array:
    """AWAC weights of a batch of advantages [B] (no gradient flows through them).

    "softmax": B * softmax(A / lam) (mean weight 1, as the AWAC reference code);
    "clip": min(exp(A / lam), max_weight) (exponent capped first, so no overflow);
    "standardised": B * softmax(z / lam), z = (A - mean A) / std A over the batch: with +-1000
    rewards A / lam spans hundreds, so the plain softmax puts the whole batch on one row; z keeps
    the weights' spread independent of the reward scale."""
    advantage = jax.lax.stop_gradient(advantage)
    if cfg.weighting == "softmax":
        return jax.nn.softmax(advantage / lam) * advantage.shape[0]
    if cfg.weighting == "standardised":
        z = (advantage - jnp.mean(advantage)) / (jnp.std(advantage) + 1e-6)
        return jax.nn.softmax(z / lam) * advantage.shape[0]
    return jnp.exp(jnp.minimum(advantage / lam, math.log(cfg.max_weight)))


def effective_sample_size(weights: jax.Array) -> jax.Array:
    """(sum w)^2 / sum w^2: how many of the batch's rows the weighted loss learns from."""
    return jnp.square(jnp.sum(weights)) / jnp.maximum(jnp.sum(jnp.square(weights)), 1e-30)


def policy_loss(
    policy_params: Params,
    critic_params: Params,
    batch: Batch,
    key: jax.Array,
    hp: AWACHparams,
    cfg: AWACConfig,
    q_data: jax.Array | None = None,
) -> tuple[jax.Array, PolicyAux]:
    """-mean_b(log pi(a_b|s_b) * w_b), w from A = min_i Q_i(s, a) - V(s) (constants).

    V(s) = mean over ``value_samples`` draws of min_i Q_i(s, a'), a' ~ pi(s) clipped to [-1, 1],
    noise ``jax.random.normal(key, (value_samples, B, A))``. ``q_data``: min_i Q_i(s, a) [B] if
    the caller has it (``update`` takes it from the critic loss, which computed it with the same
    parameters: one critic pass fewer, ~8 % of an update's FLOPs); computed here otherwise."""
    mean, log_std = policy_dist(policy_params, batch.obs, cfg)
    logp = log_prob(mean, log_std, batch.action)  # [B]

    k = cfg.value_samples
    noise = jax.random.normal(key, (k, *mean.shape), mean.dtype)
    sampled = _sample_clipped(jax.lax.stop_gradient(mean), jax.lax.stop_gradient(log_std), noise)
    if q_data is None:  # Q at the dataset action and at the k policy samples in one critic call
        sampled = jnp.concatenate([batch.action[None].astype(sampled.dtype), sampled], axis=0)
    obs = jnp.broadcast_to(batch.obs, (sampled.shape[0], *batch.obs.shape))
    q = jnp.min(q_values(critic_params, obs, sampled, cfg), axis=0)  # [k (+ 1), B]
    if q_data is None:
        q_data, q = q[0], q[1:]
    advantage = jax.lax.stop_gradient(q_data - jnp.mean(q, axis=0))

    weights = advantage_weights(advantage, hp.lam, cfg)
    loss = -jnp.mean(logp * weights)
    aux = PolicyAux(
        advantage_mean=jnp.mean(advantage),
        advantage_std=jnp.std(advantage),
        weight_max=jnp.max(weights),
        weight_ess=effective_sample_size(weights),
        log_prob_mean=jnp.mean(logp),
        log_std_mean=jnp.mean(log_std),
    )
    return loss, aux


# --------------------------------------------------------------------------- update


def update(
    state: AWACState, batch: Batch | Mapping, key: jax.Array, hp: AWACHparams, cfg: AWACConfig
) -> tuple[AWACState, AWACMetrics]:
    """One AWAC update: critic and policy losses from the current parameters, one Adam step
    each, then the Polyak target update. Jit with ``static_argnames="cfg"``.

    ``key`` is split as ``k_critic, k_policy = jax.random.split(key)`` for the two losses."""
    batch = as_batch(batch)
    k_critic, k_policy = jax.random.split(key)
    (c_loss, c_aux), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(
        state.critic_params, state.target_critic_params, state.policy_params, batch, k_critic, hp, cfg
    )
    (p_loss, p_aux), p_grads = jax.value_and_grad(policy_loss, has_aux=True)(
        state.policy_params, state.critic_params, batch, k_policy, hp, cfg, c_aux.q_min
    )
    critic_params, critic_opt_state = adam_step(state.critic_params, c_grads, state.critic_opt_state,
                                                hp.critic_lr, None)
    policy_params, policy_opt_state = adam_step(
        state.policy_params, p_grads, state.policy_opt_state, hp.actor_lr, hp.policy_weight_decay
    )
    new_state = AWACState(
        policy_params=policy_params,
        critic_params=critic_params,
        target_critic_params=polyak(state.target_critic_params, critic_params, hp.tau),
        policy_opt_state=policy_opt_state,
        critic_opt_state=critic_opt_state,
        step=state.step + 1,
    )
    c_norm, p_norm = optax.tree.norm(c_grads), optax.tree.norm(p_grads)
    finite = jnp.all(jnp.isfinite(jnp.stack([c_loss, p_loss, c_norm, p_norm])))
    metrics = AWACMetrics(
        critic_loss=c_loss,
        policy_loss=p_loss,
        q_mean=c_aux.q_mean,
        q_target_mean=c_aux.q_target_mean,
        advantage_mean=p_aux.advantage_mean,
        advantage_std=p_aux.advantage_std,
        weight_max=p_aux.weight_max,
        weight_ess=p_aux.weight_ess,
        log_prob_mean=p_aux.log_prob_mean,
        log_std_mean=p_aux.log_std_mean,
        critic_grad_norm=c_norm,
        policy_grad_norm=p_norm,
        finite=finite,
    )
    return new_state, metrics


# --------------------------------------------------------------------------- acting


def sample_action(
    policy_params: Params, obs: jax.Array, key: jax.Array, cfg: AWACConfig, deterministic: bool | jax.Array = False
) -> jax.Array:
    """Action for a roll-out: tanh mean if ``deterministic`` (may be traced), else
    mean + std * N(0, 1) clipped to [-1, 1]."""
    mean, log_std = policy_dist(policy_params, obs, cfg)
    noise = jax.random.normal(key, mean.shape, mean.dtype)
    return jnp.where(deterministic, mean, _sample_clipped(mean, log_std, noise))


def act(
    state: AWACState, obs: jax.Array, key: jax.Array, cfg: AWACConfig, deterministic: bool | jax.Array = False
) -> jax.Array:
    return sample_action(state.policy_params, obs, key, cfg, deterministic)


# --------------------------------------------------------------------------- the learner of a run


KEYS = config_keys.keys(AWACConfig, AWACHparams)  # the config keys AWAC reads
TRACED = config_keys.keys(AWACHparams)  # the traced ones (sweepable)
# What to change when its losses become NaN/inf (``Learner.divergence_advice``): smaller steps, or
# a larger lambda, which flattens the exp(A / lambda) weights that large advantages blow up.
DIVERGENCE_ADVICE = "lower learner.actor_lr / learner.critic_lr or raise learner.lam"


def learner(cfg) -> Bound:
    """AWAC with the run's ``[learner]`` settings: the learner of methods awac, clfd and
    (``early.learner=awac``) early. Its update treats rows from D and R alike."""
    return Bound(init, lambda state, batch, is_demo, key, hp, static: update(state, batch, key, hp, static), act,
                 td_error, config_keys.from_config(AWACConfig, cfg), config_keys.from_config(AWACHparams, cfg),
                 AWACMetrics, DIVERGENCE_ADVICE)
