"""Shared, session-scoped compiled functions: MJX compiles take 10-40 s each on 2 CPU cores,
so every test that needs a task's step / oracle uses the same jitted callables; the one tiny
run config every end-to-end test trains (``tiny``); and ``POINT``, the override that puts a
run on PointReachV0 (envs/point.py: ReachWithObstacleV0's rules on a pure-JAX point hand, whose
programs compile in seconds), which the method, trainer, sweep, checkpoint, Gymnasium and viewer
tests run on. Tests of the physics, the Push tasks and the recorded metrics stay on the MJX tasks."""

from __future__ import annotations

import concurrent.futures
import contextlib
import functools
import os

# Four CPU devices, so the sweep's sharding over a device mesh is tested on one host (set before
# JAX starts; subprocesses inherit it). Programs that do not shard run on the first device.
os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4").strip()

# Persistent compilation cache (environment, so subprocesses such as `train.py` runs share it): a
# second run of the suite on the same machine, and a subprocess compiling a program this process
# already compiled, skip the compile.
from clfd_jax.running.compile_cache import default_dir  # noqa: E402  (imports no JAX)

os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", default_dir())
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")

import jax  # noqa: E402
import pytest  # noqa: E402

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


# A run on the point hand: any Reach config with this override (its run folder is named after
# the task's short name, e.g. ``point_reach_v0_clfd_s0``: ``runner.run_name``).
POINT_TASK = "PointReachV0"
POINT = f"env.task={POINT_TASK}"

# The tiny run: 32-unit networks, batches of 16, a pool of 4 demos, 2 training episodes per
# iteration, and for each method only the keys it reads (a run refuses a key it would ignore).
TINY = ["learner.policy_hidden=[32]", "learner.critic_hidden=[32]", "learner.batch_size=16",
        "learner.buffer_capacity=5000", "demos.pool_size=4", "train.episodes_per_iteration=2"]
TINY_METHOD = {
    "awac": ["demos.num_offline_demos=2", "learner.offline_updates=20"],
    "ddpgfd_bc": ["demos.num_offline_demos=2"],
    "clfd": ["curriculum.n_eval=2", "curriculum.n_train=2", "curriculum.max_candidates=4", "curriculum.demo_budget=2"],
    "early": ["curriculum.demo_budget=2"],
}


def tiny_overrides(method: str, *extra: str) -> list[str]:
    """The tiny run's overrides for ``method``, then ``extra``."""
    return [*TINY, *TINY_METHOD.get(method, ()), *extra]


@pytest.fixture(scope="session")
def tiny():
    """``tiny(method, *extra)``: the tiny run's overrides for ``method`` (``tiny_overrides``)."""
    return tiny_overrides


@contextlib.contextmanager
def _host_call(teleop, fn, *args):
    """Runs a blocking host-side call (``demonstrate``, ``ask``...) in a thread and yields its
    future. A test that fails while the call waits for the page closes ``teleop``, which makes
    the call raise, so the failure is reported instead of the suite hanging on the thread."""
    ex = concurrent.futures.ThreadPoolExecutor(1)
    job = ex.submit(fn, *args)
    try:
        yield job
    except BaseException:
        teleop.close()
        raise
    finally:
        ex.shutdown(wait=True)


@pytest.fixture(scope="session")
def host_call():
    return _host_call
