"""What a benchmark ran on: host, CPU, JAX devices, XLA flags, package versions, load."""

from __future__ import annotations

import importlib.metadata as md
import os
import platform
import socket

import jax

PACKAGES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "flax", "optax", "numpy")


def _version(pkg: str) -> str | None:
    try:
        return md.version(pkg)
    except md.PackageNotFoundError:
        return None


def _cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def machine_info() -> dict:
    devs = jax.devices()
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "host": socket.gethostname(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_model": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpu_usable": usable,
        "jax_backend": jax.default_backend(),
        "jax_devices": [str(d) for d in devs],
        "device_kind": devs[0].device_kind,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "matmul_precision": jax.config.jax_default_matmul_precision,  # None: the backend default (TF32 on GPU)
        "loadavg_start": os.getloadavg(),  # a busy shared host shows here
        "versions": {p: _version(p) for p in PACKAGES},
    }
