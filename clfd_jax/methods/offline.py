"""Offline-demo baselines: ``demos.num_offline_demos`` random pool demos in D before training,
then online learning with every episode from the task's own start distribution rho_0.

``OfflineDemos`` (method ``awac``) learns with AWAC; ``DDPGfDBC`` (method ``ddpgfd_bc``) is the
same protocol with its own learner (``agents.ddpgfd_bc``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax

from clfd_jax.agents import awac, ddpgfd_bc
from clfd_jax.methods.base import Method

if TYPE_CHECKING:
    from clfd_jax.schema import Config


class OfflineDemos(Method):
    name = "awac"
    baseline = True
    Hparams = None
    agent = awac  # the learner's module

    def __init__(self, cfg: Config, env):
        self.cfg, self.env = cfg, env

    @classmethod
    def config_keys(cls, cfg: Config) -> tuple[str, ...]:
        return ("demos.num_offline_demos", *cls.agent.KEYS)

    def learner(self, cfg: Config | None = None):
        return self.agent.learner(self.cfg if cfg is None else cfg)

    def hparams(self, cfg: Config | None = None):
        return None

    def max_demos(self) -> int:
        return max(self.cfg.demos.num_offline_demos, 1)

    def init(self, key, pool):
        n = self.cfg.demos.num_offline_demos
        pick = jax.random.choice(key, pool.length.shape[0], (n,), replace=False)
        return (), jax.tree.map(lambda x: x[pick], pool)

    def artifacts(self, state, out_dir) -> dict:
        return {}

    def iteration(self, steps, state, hp):
        key, sub = jax.random.split(state.key)
        starts = jax.vmap(self.env.sample_start)(jax.random.split(sub, self.cfg.train.episodes_per_iteration))
        return steps.train_on(state.replace(key=key), starts, hp)


class DDPGfDBC(OfflineDemos):
    name = "ddpgfd_bc"
    agent = ddpgfd_bc
