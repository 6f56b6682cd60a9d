"""JAX's persistent compilation cache, on by default for the command-line tools.

Compilation is the largest single cost of a clfd run (~65 s of a 2-minute quickstart run on
the 2-core CPU; ~75 s of a 60k-step ReachWithObstacleV0 run on an H200), and most runs repeat
a program an earlier run compiled: another seed, another value of a traced knob, a resumed or
rerun run. With the cache the second one loads it in seconds. ``JAX_COMPILATION_CACHE_DIR``
chooses the folder (default ``~/.cache/clfd_jax/jax``); ``CLFD_JAX_NO_COMPILE_CACHE=1`` turns
the cache off (e.g. to time compilation).
"""

from __future__ import annotations

import os
import pathlib


def default_dir() -> str:
    root = os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")
    return str(pathlib.Path(root) / "clfd_jax" / "jax")


def enable() -> str | None:
    """Points JAX at the cache folder (before the first compile); returns it, or None when off."""
    if os.environ.get("CLFD_JAX_NO_COMPILE_CACHE", "") not in ("", "0"):
        return None
    import jax

    path = os.environ.get("JAX_COMPILATION_CACHE_DIR") or default_dir()
    jax.config.update("jax_compilation_cache_dir", path)
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in os.environ:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    return path


def compiling_note(what: str) -> str:
    """The line a command prints before a long compile: what it compiles, and that the next run
    loads it from the cache (or that the cache is off)."""
    import jax

    path = jax.config.jax_compilation_cache_dir
    if not path:
        return f"compiling {what} (a few minutes on a CPU; the compile cache is off, so every run compiles)"
    return (f"compiling {what} (first run on this machine: a few minutes on a CPU; later runs load it from "
            f"the compile cache, {path})")
