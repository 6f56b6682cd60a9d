"""clfd-jax: active curriculum learning from demonstrations on MJX tasks.

``clfd_jax.load_policy(run_dir)``: a trained run's policy (``clfd_jax.running.policy_io``). Submodules are
imported on use, so ``import clfd_jax`` stays cheap and starts no JAX backend.
"""

from __future__ import annotations


def __getattr__(name: str):
    if name == "load_policy":
        from clfd_jax.running.policy_io import load_policy

        return load_policy
    raise AttributeError(f"module 'clfd_jax' has no attribute {name!r}")


__all__ = ["load_policy"]
