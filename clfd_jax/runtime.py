"""Process-wide JAX settings that every command-line tool applies before it builds anything.

* the persistent compilation cache (``clfd_jax.compile_cache``);
* full float32 matmuls. JAX's default on Ampere and later NVIDIA GPUs is TF32 (a 10-bit
  mantissa) for every float32 dot, the MJX physics' included. MuJoCo Playground sets
  ``jax_default_matmul_precision="highest"`` because TF32 destabilised its RL training (its
  issue #86), and the paper-settings clfd run of this project diverged on an H200 under TF32
  where the same run on the CPU (always full float32) converged (docs/PERFORMANCE.md). Exact
  float32 also makes GPU and CPU runs of one config agree to rounding. It costs GPU matmul speed;
  ``JAX_DEFAULT_MATMUL_PRECISION=tensorfloat32`` (or any JAX precision name) overrides it. The
  CPU is unaffected (its float32 dots are exact either way).
"""

from __future__ import annotations

import os

import jax

from clfd_jax import compile_cache

DEFAULT_MATMUL_PRECISION = "highest"


def configure() -> dict:
    """Applies both settings (call before the first compile); returns what was chosen."""
    return {"compile_cache": compile_cache.enable(), "matmul_precision": set_matmul_precision()}


def set_matmul_precision() -> str:
    """Full float32 unless ``JAX_DEFAULT_MATMUL_PRECISION`` names another; returns the setting
    (benchmarks call this alone: they time what a run does, without the compilation cache)."""
    if not os.environ.get("JAX_DEFAULT_MATMUL_PRECISION"):
        jax.config.update("jax_default_matmul_precision", DEFAULT_MATMUL_PRECISION)
    return jax.config.jax_default_matmul_precision


def reduced_matmul_precision() -> bool:
    """Whether float32 dots may run below full precision here (a GPU with a non-exact setting)."""
    return jax.default_backend() == "gpu" and jax.config.jax_default_matmul_precision not in ("highest", "float32")
