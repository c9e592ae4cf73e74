"""JAX's persistent compilation cache for the ``trirotor`` command.

A command's analyses and diffrax runs compile the same computations every time it runs; with the
cache, a second run loads them from disk (``$TRIROTOR_JAX_CACHE_DIR``, default
``~/.cache/trirotor/jax``; an empty value turns it off). The library itself leaves JAX's
configuration alone: a program that imports trirotor opts in with :func:`enable_jax_cache`.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["JAX_CACHE_ENV", "enable_jax_cache", "jax_cache_dir"]

JAX_CACHE_ENV = "TRIROTOR_JAX_CACHE_DIR"
MIN_COMPILE_SECONDS = 0.2
"""Computations that compile faster than this are not written (loading costs about as much)."""


def jax_cache_dir() -> Path | None:
    """``$TRIROTOR_JAX_CACHE_DIR`` (None if set empty), else ``~/.cache/trirotor/jax``."""
    env = os.environ.get(JAX_CACHE_ENV)
    if env is not None:
        return Path(env) if env else None
    return Path.home() / ".cache" / "trirotor" / "jax"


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
