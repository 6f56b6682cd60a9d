"""The AWAC baseline: ``demos.num_offline_demos`` random pool demos in D before training, then
online AWAC with every episode from the task's own start distribution rho_0."""

from __future__ import annotations

import jax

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
