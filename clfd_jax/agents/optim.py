"""The optimiser step every learner takes: Adam with a traced learning rate, and Polyak averaging.

Only Adam's moment estimates live in the optimiser state; the learning rate (and weight decay)
are traced hyperparameters passed at every update, so they are never baked into the compiled
program and a sweep can vmap over them.
"""

from __future__ import annotations

import jax
import optax

from clfd_jax.agents.networks import Params

ADAM = optax.scale_by_adam(b1=0.9, b2=0.999, eps=1e-8)


def adam_step(params, grads, opt_state, lr, weight_decay):
    """One Adam step with traced lr and torch-style coupled L2 (g + wd * p enters the moments)."""
    if weight_decay is not None:
        grads = jax.tree.map(lambda g, p: g + weight_decay * p, grads, params)
    updates, opt_state = ADAM.update(grads, opt_state, params)
    params = jax.tree.map(lambda p, u: p - lr * u, params, updates)
    return params, opt_state


def polyak(target: Params, online: Params, tau: jax.Array) -> Params:
    """target <- (1 - tau) target + tau online."""
    return jax.tree.map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)
