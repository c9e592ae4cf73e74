"""JAX's persistent compilation cache for the ``trirotor`` command.

A command's analyses and diffrax runs compile the same computations every time it runs; with the
cache, a second run loads them from disk. The command turns it on in ``$TRIROTOR_JAX_CACHE_DIR``,
by default ``~/.cache/trirotor/jax`` beside the kernel cache; an empty setting turns it off.

jaxlib 0.9.2 logs two "Target machine feature +prefer-no-gather/-scatter is not supported on the
host machine" errors and one "Assume version compatibility" warning for every executable it
loads from the cache (LLVM tuning flags its own compiler set, on the same machine: openxla/xla
issue 44565), which would bury a command's output. :func:`quiet_cache_loads` raises the
threshold of XLA's C++ log to fatal messages for the command's process (an XLA error still
reaches the command as a Python exception). The library itself leaves JAX's configuration
alone: a program that imports trirotor opts in with :func:`enable_jax_cache`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from trirotor.files import user_cache_dir

__all__ = [
    "JAX_CACHE_ENV",
    "cache_settings",
    "call_with_jax_settings",
    "enable_jax_cache",
    "jax_cache_dir",
    "quiet_cache_loads",
]

T = TypeVar("T")

JAX_CACHE_ENV = "TRIROTOR_JAX_CACHE_DIR"
MIN_COMPILE_SECONDS = 0.2
"""Computations that compile faster than this are not written (loading costs about as much)."""
_SETTINGS = (
    "jax_compilation_cache_dir",
    "jax_persistent_cache_min_compile_time_secs",
    "jax_logging_level",
)


def jax_cache_dir() -> Path | None:
    """``$TRIROTOR_JAX_CACHE_DIR`` if set (None, no cache, when it is empty), else
    ``~/.cache/trirotor/jax``."""
    env = os.environ.get(JAX_CACHE_ENV)
    if env is None:
        return user_cache_dir() / "jax"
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


def quiet_cache_loads() -> None:
    """Show only fatal messages of XLA's C++ log (and of JAX's Python loggers) in this process,
    so that loading from the cache prints nothing (see the module doc)."""
    import jax

    jax.config.update("jax_logging_level", "CRITICAL")


def cache_settings() -> dict[str, object]:
    """This process's cache and log settings (the two functions above), for a second process
    doing part of its work (:func:`call_with_jax_settings`)."""
    import jax

    return {name: getattr(jax.config, name) for name in _SETTINGS}


def call_with_jax_settings(settings: dict[str, object], function: Callable[..., T], *args) -> T:
    """``function(*args)`` under ``settings``, JAX configuration names and values: those that
    :func:`cache_settings` read in another process (a second process's part of that process's
    work), and any others the second process needs. They are set before ``function`` runs; a
    setting that JAX reads when its backend starts (``jax_cpu_enable_async_dispatch``) holds
    because importing trirotor starts none."""
    import jax

    for name, value in settings.items():
        jax.config.update(name, value)
    return function(*args)
