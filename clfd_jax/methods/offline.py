"""Offline-demo baselines: ``demos.num_offline_demos`` random pool demos in D before training,
then online learning with every episode from the task's own start distribution rho_0.

``OfflineDemos`` (method ``awac``) learns with the Trainer's default AWAC learner; ``DDPGfDBC``
(method ``ddpgfd_bc``) is the same protocol with its own learner (``agents.ddpgfd_bc``).
"""

from __future__ import annotations

import jax

from clfd_jax.agents import Learner, ddpgfd_bc
from clfd_jax.config import Config


class OfflineDemos:
    def __init__(self, cfg: Config, env):
        self.cfg, self.env = cfg, env

    def hparams(self):
        return None

    def max_demos(self) -> int:
        return max(self.cfg.demos.num_offline_demos, 1)

    def init(self, key, pool):
        n = self.cfg.demos.num_offline_demos
        pick = jax.random.choice(key, pool.length.shape[0], (n,), replace=False)
        return (), jax.tree.map(lambda x: x[pick], pool)

    def artifacts(self, state, out_dir) -> dict:
        return {}

    def iteration(self, trainer, state, hp):
        key, sub = jax.random.split(state.key)
        starts = jax.vmap(self.env.sample_start)(jax.random.split(sub, self.cfg.train.episodes_per_iteration))
        return trainer.train_on(state.replace(key=key), starts, hp)


class DDPGfDBC(OfflineDemos):
    def learner(self) -> Learner:
        """DDPGfD-BC with the run's shared ``learner`` settings (actor = ``policy_hidden``; the
        AWAC-only keys lam, weighting, max_weight, policy_weight_decay do not apply) and
        ``ddpgfd_bc.lambda1`` / ``action_l2`` (traced) / ``exploration_std`` / ``random_eps`` (static)."""
        L, D = self.cfg.learner, self.cfg.ddpgfd_bc
        static = ddpgfd_bc.DDPGfDBCConfig(
            actor_hidden=L.policy_hidden, critic_hidden=L.critic_hidden, num_critics=L.num_critics,
            critic_layer_norm=L.layer_norm, exploration_std=D.exploration_std, random_eps=D.random_eps,
        )
        hparams = ddpgfd_bc.DDPGfDBCHparams.create(
            actor_lr=L.actor_lr, critic_lr=L.critic_lr, discount=L.discount, tau=L.tau, lambda1=D.lambda1,
            action_l2=D.action_l2,
        )
        return Learner(
            init=lambda key, obs_size, action_size: ddpgfd_bc.init(key, obs_size, action_size, static),
            update=lambda state, batch, is_demo, key, hp: ddpgfd_bc.update(state, batch, is_demo, key, hp, static),
            act=lambda state, obs, key, deterministic: ddpgfd_bc.act(state, obs, key, static, deterministic),
            td_error=static.td_error, hparams=hparams, metrics=ddpgfd_bc.DDPGfDBCMetrics,
        )
