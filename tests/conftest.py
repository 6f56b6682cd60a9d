"""Shared, session-scoped compiled functions: MJX compiles take 10-40 s each on 2 CPU cores,
so every test that needs a task's step / oracle uses the same jitted callables."""

from __future__ import annotations

import functools
import os

import jax
import pytest

# Persistent compilation cache: a second run of the suite on the same machine skips most compiles.
jax.config.update("jax_compilation_cache_dir", os.path.expanduser("~/.cache/clfd_jax/jax"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

import envs  # noqa: E402
from envs import oracle  # noqa: E402


class TaskFns:
    """One task's env and its jitted, batched functions (compiled once per session)."""

    def __init__(self, name: str):
        self.env = envs.make(name)
        env = self.env
        self.reset_to = jax.jit(jax.vmap(env.reset_to))
        self.step = jax.jit(jax.vmap(env.step))
        # noise and speed are traced: one compile serves every noise level.
        self.demos = jax.jit(
            jax.vmap(lambda s, k, noise, speed: oracle.demonstrate(env, s, k, noise, speed), in_axes=(0, 0, None, None))
        )


@functools.lru_cache(maxsize=None)
def task_fns(name: str) -> TaskFns:
    return TaskFns(name)


@pytest.fixture(scope="session")
def fns():
    return task_fns
