"""Traced programs kept on disk beside JAX's compilation cache (``jax.export``).

JAX's persistent cache keeps compiled executables, keyed on the lowered program, so a process
still traces and lowers a function before it can look one up. For the analyses' derivatives that
is most of a warm command's time: the stabilized output-zeroing design's closed-loop Jacobian
(fourth derivatives of the model) takes about 6 s to trace and lower, and 0.4-0.7 s to load as
an exported program. :func:`stored_jit` keeps the exported program, keyed on everything that
determines it: the function and every static part of its arguments (pickled: their classes and
functions by module and name, their numbers by value), the shapes and dtypes of the arrays,
trirotor's :func:`~trirotor.provenance.source_digest`, the versions of JAX, jaxlib, equinox and
numpy, and the x64 flag. A key that names code outside trirotor and those libraries (a user's
model class, a closure) is not stored: that code could change with nothing in the key to say so.

A program is exported and first compiled under a file lock of its key, so that processes that
need it at once (the reproduction's, a test run's workers) export and compile it once: the
others wait, then load the program from the store and its executable from JAX's cache.

The store is on while JAX's persistent compilation cache is
(:func:`trirotor.jax_cache.enable_jax_cache`), in its folder's ``trirotor-traces``.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import os
import pickle
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import equinox as eqx
import jax
from filelock import FileLock
from jax import export

from trirotor.files import temporary_file
from trirotor.provenance import source_digest

__all__ = ["TRACES_FOLDER", "stored_jit", "stored_program", "trace_folder"]

TRACES_FOLDER = "trirotor-traces"

_LIBRARIES = ("jax", "jaxlib", "equinox", "numpy")
_NEUTRAL = ("builtins", "copyreg", "collections", "functools", "operator", "_operator", "_codecs")
"""Modules a pickle may name besides trirotor's and the libraries' (no numerics of their own)."""


def trace_folder() -> Path | None:
    """The trace store: ``trirotor-traces`` in JAX's compilation cache folder, or None while
    that cache is off."""
    folder = jax.config.jax_compilation_cache_dir
    return Path(folder) / TRACES_FOLDER if folder else None


class _UnkeyableError(Exception):
    """The arguments name code that the key cannot follow."""


class _KeyPickler(pickle.Pickler):
    """A pickler that refuses classes and functions outside trirotor and the libraries."""

    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, type | types.FunctionType | types.BuiltinFunctionType):
            module = getattr(obj, "__module__", None) or ""
            top = module.partition(".")[0]
            if top not in ("trirotor", *_LIBRARIES, *_NEUTRAL) or "<locals>" in getattr(
                obj, "__qualname__", "<locals>"
            ):
                raise _UnkeyableError(f"{module}.{getattr(obj, '__qualname__', obj)}")
        return NotImplemented


@functools.cache
def _versions() -> bytes:
    import importlib.metadata

    versions = [(p, importlib.metadata.version(p)) for p in _LIBRARIES]
    return repr((versions, source_digest(), jax.config.jax_enable_x64)).encode()


def _key(fn: Callable, dynamic: Any, static: Any) -> str | None:
    """The store's key of ``fn`` (trirotor's, by module and name) at these arguments, or None
    when they cannot be stored."""
    module, name = getattr(fn, "__module__", "") or "", getattr(fn, "__qualname__", "<locals>")
    if module.partition(".")[0] != "trirotor" or "<locals>" in name:
        return None
    abstract = jax.tree_util.tree_map(
        lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype, weak_type=getattr(a, "weak_type", False)),
        dynamic,
    )
    buffer = io.BytesIO()
    try:
        _KeyPickler(buffer, protocol=5).dump(eqx.combine(abstract, static))
    except (_UnkeyableError, pickle.PicklingError, TypeError, AttributeError):
        return None
    head = _versions() + f"{module}.{name}".encode() + b"\0"
    return hashlib.sha256(head + buffer.getvalue()).hexdigest()[:32]


@functools.cache
def _lapack_ready() -> bool:
    """Whether jaxlib's LAPACK kernels are set up. Lowering a linear-algebra primitive sets them
    up; calling an exported program does not, and a program with a LAPACK call then crashes the
    process (jax-ml/jax#29610), so the store is used only once they are."""
    try:
        from jaxlib import lapack

        lapack._lapack.initialize()
    except (ImportError, AttributeError):
        return False
    return True


def _load_or_export(path: Path, flat: Callable, leaves: list) -> Callable:
    """The stored program at ``path`` (exported there first if absent or unreadable), compiled
    (from JAX's cache when another process compiled it), under the key's file lock."""
    with contextlib.suppress(OSError):  # a read-only store is read
        path.parent.mkdir(parents=True, exist_ok=True)
    writable = os.access(path.parent, os.W_OK)
    with FileLock(path.with_suffix(".lock")) if writable else contextlib.nullcontext():
        try:
            exported = export.deserialize(bytearray(path.read_bytes()))
        except Exception:  # absent, or unreadable: exported again
            exported = export.export(jax.jit(flat))(*leaves)
            with temporary_file(path) as tmp:  # whole or not at all, for a process reading it
                tmp.write_bytes(exported.serialize())
        program = jax.jit(exported.call)
        jax.block_until_ready(program(*leaves))  # compiled, and in JAX's cache, inside the lock
    return program


_stored: dict[str, Callable] = {}
_plain: dict[Any, Callable] = {}


def stored_program(fn: Callable, *args: Any) -> tuple[Callable, list]:
    """``(program, leaves)``: ``program(*leaves)`` is ``fn(*args)``, traced with the arrays of
    ``args`` (its ``leaves``) as inputs and every other leaf static, and ``program`` takes any
    arrays of the same shapes in their place (called through ``jax.jit``'s C++ dispatch, for a
    search that calls it thousands of times). Its traced program is kept in the trace store
    (module doc) and loaded from it by later processes; without the store, or for arguments
    that cannot be keyed, it is traced in this process alone."""
    dynamic, static = eqx.partition(args, eqx.is_array)
    leaves, treedef = jax.tree_util.tree_flatten(dynamic)

    def flat(*leaves: Any) -> Any:
        return fn(*eqx.combine(jax.tree_util.tree_unflatten(treedef, leaves), static))

    folder = trace_folder()
    key = _key(fn, dynamic, static) if folder is not None and _lapack_ready() else None
    if key is not None:
        # not exportable (a callback, an unregistered output type): traced here alone
        with contextlib.suppress(ValueError, TypeError, NotImplementedError, ImportError):
            if key not in _stored:
                _stored[key] = _load_or_export(folder / f"{key}.jaxexport", flat, leaves)
        if key in _stored:
            return _stored[key], leaves
    try:
        plain = _plain.setdefault((fn, treedef, static), jax.jit(flat))
    except TypeError:  # unhashable static leaves: one program for this call
        plain = jax.jit(flat)
    return plain, leaves


def stored_jit(fn: Callable) -> Callable:
    """``fn`` traced and compiled as by ``eqx.filter_jit`` (arrays traced, every other leaf
    static), its traced program kept in the trace store (:func:`stored_program`)."""

    @functools.wraps(fn)
    def call(*args: Any) -> Any:
        program, leaves = stored_program(fn, *args)
        return program(*leaves)

    return call
