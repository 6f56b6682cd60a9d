"""Learning methods: each decides where training episodes start and which demos enter D.

A method is one module with a class that has

    hparams() -> pytree | None                  # its traced knobs (part of trainer.Hparams)
    max_demos() -> int                          # demo-buffer capacity, in episodes (static)
    init(key, pool) -> (strategy_state, demos)  # demos: Trajectory [N, T] put in D up front
    iteration(trainer, state, hp) -> (state, metrics)   # one jitted training iteration
    artifacts(state, out_dir) -> dict           # end of run: its plots, and facts for the summary
    learner() -> agents.Learner                 # optional: its own learner (default: AWAC)

and one entry in ``REGISTRY`` (plus its name in ``clfd_jax.config.METHODS`` and a config file
per task). Everything shared (roll-outs, buffers, learner updates, evaluation) is in
``clfd_jax.trainer``.
"""

from __future__ import annotations

from clfd_jax.config import Config
from clfd_jax.methods.clfd import CLfD
from clfd_jax.methods.early import Early
from clfd_jax.methods.offline import DDPGfDBC, OfflineDemos

REGISTRY = {"awac": OfflineDemos, "clfd": CLfD, "early": Early, "ddpgfd_bc": DDPGfDBC}


def make(cfg: Config, env):
    try:
        cls = REGISTRY[cfg.method.name]
    except KeyError:
        raise ValueError(f"unknown method {cfg.method.name!r}; valid methods: {', '.join(REGISTRY)}") from None
    return cls(cfg, env)
