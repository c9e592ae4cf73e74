"""JAX's persistent compilation cache for the ``trirotor`` command.

A command's analyses and diffrax runs compile the same computations every time it runs; with the
cache, a second run loads them from disk. It is opt-in: set ``$TRIROTOR_JAX_CACHE_DIR`` to a
folder. It is not on by default because jaxlib 0.9.2 logs two "Target machine feature ... is not
supported on the host machine" errors for every executable it loads from the cache on this
project's machines (tuning flags, prefer-no-gather/scatter, that its own compiler set), which
would bury a command's output. The library itself leaves JAX's configuration alone: a program
that imports trirotor opts in with :func:`enable_jax_cache`.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["JAX_CACHE_ENV", "enable_jax_cache", "jax_cache_dir"]

JAX_CACHE_ENV = "TRIROTOR_JAX_CACHE_DIR"
MIN_COMPILE_SECONDS = 0.2
"""Computations that compile faster than this are not written (loading costs about as much)."""


def jax_cache_dir() -> Path | None:
    """``$TRIROTOR_JAX_CACHE_DIR``, or None (no cache) when it is unset or empty."""
    env = os.environ.get(JAX_CACHE_ENV, "")
    return Path(env) if env else None


def enable_jax_cache(path: str | os.PathLike[str] | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache in ``path`` (default :func:`jax_cache_dir`);
    returns the folder, or None when the cache is turned off."""
    import jax

    folder = Path(path) if path is not None else jax_cache_dir()
    if folder is None:
        return None
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    return folder
