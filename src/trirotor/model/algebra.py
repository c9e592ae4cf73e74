"""The array namespace a law is written against: ``jax.numpy``, or :data:`sym` to trace it.

Every control law, reference and output of the toolkit is written once, as a function of an
array namespace ``xp`` (the subset of ``jax.numpy`` below). Called with ``xp = jax.numpy`` it runs
in JAX (jit, vmap, autodiff); called with ``xp = sym`` on arrays of sympy symbols it returns the
same mathematics as sympy expressions, which the fast path differentiates and compiles
(:mod:`trirotor.simulation.fast`). Arrays under ``sym`` are numpy object arrays of expressions,
so indexing, slicing, ``@``, ``+`` and ``*`` behave as they do on JAX arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np
import sympy as sp

__all__ = [
    "Entry",
    "SymbolicTwin",
    "is_symbolic",
    "leaf_values",
    "sym",
    "symbol_array",
    "symbolic_twin",
]


def _elementwise(function):
    def apply(*args):
        arrays = [np.asarray(a, dtype=object) for a in args]
        out = np.vectorize(function, otypes=[object])(*arrays)
        return out[()] if out.ndim == 0 else out

    apply.__name__ = function.__name__ if hasattr(function, "__name__") else "apply"
    return apply


class _Linalg:
    @staticmethod
    def norm(v: Any) -> sp.Expr:
        v = np.asarray(v, dtype=object).ravel()
        return sp.sqrt(sum((a * a for a in v), sp.Integer(0)))


def _min(*args: sp.Expr) -> sp.Expr:
    """min, unevaluated: sympy's evaluation compares the arguments by factoring their
    differences, a minute and more on a traced law's expressions, for a kernel that is the same."""
    return sp.Min(*args, evaluate=False)


def _max(*args: sp.Expr) -> sp.Expr:
    """max, unevaluated (see :func:`_min`)."""
    return sp.Max(*args, evaluate=False)


class Entry(sp.Function):
    """Entry(base, index, rows, stride): in the run of symbols of one leaf (:func:`symbol_array`)
    that starts at the symbol ``base``, the one ``clip(index, 0, rows - 1) * stride`` places
    after it, ``index`` an integer-valued expression of the state: a table read at a computed
    index, which the fast path prints as one array read (:func:`SymbolicNamespace.take`)."""

    nargs = 4
    is_real = True


def _leaf_run(a: np.ndarray) -> bool:
    """Whether the symbols of ``a`` (row major) are consecutive symbols of one leaf."""
    names = [getattr(e, "name", "") for e in a.ravel()]
    heads = [n.rpartition("_") for n in names]
    if not all(sep and index.isdigit() for _, sep, index in heads):
        return False
    first = int(heads[0][2])
    return all(h == heads[0][0] and int(i) == first + k for k, (h, _, i) in enumerate(heads))


class SymbolicNamespace:
    """The ``jax.numpy`` subset of the laws, on sympy expressions (object arrays)."""

    pi = sp.pi
    linalg = _Linalg()
    sin = staticmethod(_elementwise(sp.sin))
    cos = staticmethod(_elementwise(sp.cos))
    tan = staticmethod(_elementwise(sp.tan))
    arcsin = staticmethod(_elementwise(sp.asin))
    arctan = staticmethod(_elementwise(sp.atan))
    arctan2 = staticmethod(_elementwise(sp.atan2))
    sqrt = staticmethod(_elementwise(sp.sqrt))
    abs = staticmethod(_elementwise(sp.Abs))
    minimum = staticmethod(_elementwise(_min))
    maximum = staticmethod(_elementwise(_max))

    @staticmethod
    def clip(a: Any, lo: Any, hi: Any) -> Any:
        return _elementwise(lambda v, a_, b_: _min(_max(v, a_), b_))(a, lo, hi)

    @staticmethod
    def where(condition: Any, a: Any, b: Any) -> Any:
        return _elementwise(lambda c, u, v: sp.Piecewise((u, c), (v, True)))(condition, a, b)

    @staticmethod
    def array(values: Any) -> np.ndarray:
        return np.array(values, dtype=object)

    @staticmethod
    def asarray(values: Any) -> np.ndarray:
        return np.asarray(values, dtype=object)

    @staticmethod
    def stack(values: Any) -> np.ndarray:
        return np.stack([np.asarray(v, dtype=object) for v in values])

    @staticmethod
    def concatenate(values: Any) -> np.ndarray:
        return np.concatenate([np.atleast_1d(np.asarray(v, dtype=object)) for v in values])

    @staticmethod
    def eye(n: int) -> np.ndarray:
        return np.array(sp.eye(n).tolist(), dtype=object)

    @staticmethod
    def zeros(shape: Any) -> np.ndarray:
        return np.full(shape, sp.Integer(0), dtype=object)

    @staticmethod
    def take(a: Any, index: Any, axis: int | None = None, mode: str | None = None) -> Any:
        """``jnp.take(a, index, axis, mode="clip")`` for a scalar integer-valued expression
        ``index`` and axis None (a flattened) or 0: a table read at a computed index
        (:class:`Entry`), so the kernel reads one row, not the table. ``a`` must hold a leaf's
        symbols in their order (a leaf, reshaped or sliced by rows), and ``mode`` be "clip" (an
        index beyond the table reads its first or last row, on both backends; JAX's default,
        NaN, has no kernel counterpart)."""
        a = np.asarray(a, dtype=object)
        if axis is None:
            a = a.ravel()
        elif axis != 0:
            raise ValueError(f"take: axis must be None or 0 in a traced law, got {axis}")
        index = sp.sympify(index)
        if index.is_Integer:
            return a[int(index)]
        if mode != "clip":
            raise ValueError(
                f'take: a traced law reads a table at a computed index with mode="clip", got '
                f"mode={mode!r}"
            )
        if not _leaf_run(a):
            raise ValueError(
                "take: a traced law reads a table at a computed index only from a leaf of the "
                "controller (its symbols in order), not from computed values"
            )
        stride = int(np.prod(a.shape[1:], dtype=int))
        first = np.asarray(a[0], dtype=object).ravel()
        row = np.array([Entry(e, index, a.shape[0], stride) for e in first], dtype=object)
        return row[0] if a.ndim == 1 else row.reshape(a.shape[1:])

    @staticmethod
    def dot(a: Any, b: Any) -> Any:
        return np.dot(np.asarray(a, dtype=object), np.asarray(b, dtype=object))


sym = SymbolicNamespace()
"""The sympy namespace: ``law(sym, ...)`` returns the law's expressions."""


def is_symbolic(xp: Any) -> bool:
    """True when ``xp`` is :data:`sym` (a law being traced, not run)."""
    return isinstance(xp, SymbolicNamespace)


def symbol_array(prefix: str, shape: tuple[int, ...]) -> np.ndarray:
    """An object array of real symbols ``prefix_0, prefix_1, ...`` (row major) of ``shape``."""
    size = int(np.prod(shape, dtype=int))
    symbols = [sp.Symbol(f"{prefix}_{i}", real=True) for i in range(size)]
    return np.array(symbols, dtype=object).reshape(shape)


@dataclass(frozen=True)
class SymbolicTwin:
    """A pytree with every array leaf replaced by symbols, and the order they are read in.

    Attributes:
        tree: the same structure, each leaf an object array of symbols (a plain symbol for a
            scalar leaf); static fields are kept.
        symbols: all leaf symbols, leaf by leaf in pytree order, each row major.
    """

    tree: Any
    symbols: tuple[sp.Symbol, ...]


def symbolic_twin(
    tree: Any, prefix: str, is_leaf: Callable[[Any], bool] | None = None
) -> SymbolicTwin:
    """The symbolic twin of ``tree``: the values of its leaves, flattened in the order of
    ``SymbolicTwin.symbols``, are ``np.concatenate([np.ravel(l) for l in jax.tree.leaves(tree)])``.

    Leaves for which ``is_leaf`` holds are kept as they are (they are not numbers to lower).
    """
    leaves, treedef = jax.tree.flatten(tree, is_leaf=is_leaf)
    out, symbols = [], []
    for leaf in leaves:
        if is_leaf is not None and is_leaf(leaf):
            out.append(leaf)
            continue
        shape = np.shape(leaf)
        block = symbol_array(f"{prefix}{len(symbols)}", shape)
        symbols.extend(block.ravel().tolist())
        out.append(block[()] if block.ndim == 0 else block)
    return SymbolicTwin(jax.tree.unflatten(treedef, out), tuple(symbols))


def leaf_values(tree: Any, is_leaf: Callable[[Any], bool] | None = None) -> np.ndarray:
    """The float64 values of :func:`symbolic_twin`'s symbols, in the same order."""
    leaves = jax.tree.leaves(tree, is_leaf=is_leaf)
    kept = [
        np.ravel(np.asarray(leaf, dtype=np.float64))
        for leaf in leaves
        if is_leaf is None or not is_leaf(leaf)
    ]
    return np.concatenate(kept) if kept else np.zeros(0)
