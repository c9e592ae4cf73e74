"""References r(t) in the kernels: their derivatives r', r'', r''' generated from their definitions.

Each reference class is defined once (:mod:`trirotor.control.references`, ``target(xp, t)``);
here its definition is traced into sympy (:func:`~trirotor.model.algebra.symbolic_twin`), its
time derivatives up to third order are taken by sympy, and numba code is generated for them.
A reference is encoded in a float64 vector of :data:`REFERENCE_SIZE` entries
(:func:`encode_reference`): a base block ``[kind, leaves...]`` (SetPoint, Circle, Spiral), or for
Switched ``[kind, time, duration, 0]`` followed by the base blocks of ``before`` and ``after``.
Switched is generated once per shaping from ``Switched.combine``, whose inputs (the two targets)
carry their own derivatives, so any pair of base references switches without new code.
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp

from trirotor.control.references import Circle, Reference, SetPoint, Spiral, Switched
from trirotor.model.algebra import leaf_values, sym, symbol_array, symbolic_twin
from trirotor.model.newton_euler import Program
from trirotor.simulation.fast.codegen import generate_kernel

__all__ = ["JET_ORDER", "REFERENCE_SIZE", "encode_reference", "reference_source"]

JET_ORDER = 3
"""r and its first three derivatives: output zeroing of the position needs r''' (Eq. 35)."""
BASES = (SetPoint, Circle, Spiral)
SHAPINGS = ("step", "minimum_jerk")
_BLOCK = 8
_HEAD = 4
REFERENCE_SIZE = _HEAD + 2 * _BLOCK
"""Length of an encoded reference."""
_T = sp.Symbol("t", real=True)


def _canonical(kind: type) -> Reference:
    """An instance of a base kind, for its structure (its numbers are not used)."""
    return kind(np.zeros(3))


def _switched(shaping: str) -> Switched:
    zero = SetPoint(np.zeros(3))
    return Switched(zero, zero, 0.0, shaping=shaping)


def _not_reference(node: object, root: object) -> bool:
    return isinstance(node, Reference) and node is not root


def _base_code(ref: Reference) -> float:
    for code, kind in enumerate(BASES):
        if type(ref) is kind:
            return float(code)
    if isinstance(ref, Switched):
        raise ValueError("reference: a Switched reference inside a Switched one is not supported")
    raise ValueError(
        f"reference: {type(ref).__name__} is not supported by the numba backend; supported: "
        "SetPoint, Circle, Spiral, Switched (of those)"
    )


def _base_block(ref: Reference) -> list[float]:
    values = leaf_values(ref).tolist()
    return [_base_code(ref), *values] + [0.0] * (_BLOCK - 1 - len(values))


def encode_reference(ref: Reference) -> np.ndarray:
    """The float64 encoding of ``ref`` read by the generated ``reference_derivatives``."""
    if isinstance(ref, Switched):
        own = leaf_values(ref, lambda n: _not_reference(n, ref)).tolist()
        head = [float(len(BASES) + SHAPINGS.index(ref.shaping)), *own, 0.0]
        out = head + _base_block(ref.before) + _base_block(ref.after)
    else:
        out = _base_block(ref) + [0.0] * (REFERENCE_SIZE - _BLOCK)
    return np.asarray(out, dtype=np.float64)


def _total_derivative(expr: sp.Expr, rates: dict[sp.Symbol, sp.Expr]) -> sp.Expr:
    """d/dt of ``expr`` when each symbol s of ``rates`` changes at ``rates[s]`` (t at 1)."""
    out = sp.diff(expr, _T)
    for s, rate in rates.items():
        out += sp.diff(expr, s) * rate
    return out


def _jet(expressions: list[sp.Expr], rates: dict[sp.Symbol, sp.Expr]) -> list[sp.Expr]:
    """The derivatives 0..JET_ORDER of each expression, row by row (r, r', r'', r''')."""
    rows = [list(expressions)]
    for _ in range(JET_ORDER):
        rows.append([_total_derivative(e, rates) for e in rows[-1]])
    return [e for row in rows for e in row]


def _outputs() -> list[tuple[str, list[str]]]:
    return [("out", [f"{k}, {i}" for k in range(JET_ORDER + 1) for i in range(3)])]


@functools.cache
def reference_source() -> str:
    """Source of the generated jets and of ``reference_derivatives(t, rp, out)``."""
    parts = []
    for code, kind in enumerate(BASES):
        twin = symbolic_twin(_canonical(kind), "r")
        target = list(np.asarray(twin.tree.target(sym, _T), dtype=object))
        parts.append(
            generate_kernel(
                f"_jet_{code}",
                [("t", _T), ("b", [sp.Symbol("unused_kind"), *twin.symbols])],
                Program((), tuple(_jet(target, {}))),
                _outputs(),
                f"{kind.__name__}: r(t) and its first three derivatives into out[0:4].",
            ).source
        )
    jets = symbol_array("j", (2, JET_ORDER + 1, 3))  # the before and after targets' jets
    rates = {jets[s, k, i]: jets[s, k + 1, i] for s in range(2) for k in range(3) for i in range(3)}
    for j, shaping in enumerate(SHAPINGS):
        ref = _switched(shaping)
        twin = symbolic_twin(ref, "s", lambda n, ref=ref: _not_reference(n, ref))
        combined = twin.tree.combine(sym, _T, jets[0, 0], jets[1, 0])
        parts.append(
            generate_kernel(
                f"_switch_{j}",
                [("t", _T), ("h", [sp.Symbol("unused_kind"), *twin.symbols]),
                 ("jb", jets[0]), ("ja", jets[1])],
                Program((), tuple(_jet(list(combined), rates))),
                _outputs(),
                f"Switched ({shaping}): out[0:4] from the jets of before and after.",
            ).source
        )  # fmt: skip
    parts.append(_dispatcher())
    return "\n\n".join(parts)


def _dispatcher() -> str:
    n = len(BASES)
    base = "\n".join(
        f"    {'if' if c == 0 else 'elif'} kind == {float(c)!r}:\n        _jet_{c}(t, b, out)"
        for c in range(n)
    )
    switch = "\n".join(
        f"    {'if' if j == 0 else 'elif'} kind == {float(n + j)!r}:\n"
        f"        _switch_{j}(t, rp[0:{_HEAD}], out[4:8], out[8:12], out[0:4])"
        for j in range(len(SHAPINGS))
    )
    return f'''@njit(cache=True, error_model="numpy", _nrt=False)
def _base(t, b, out):
    """The base reference of block b: r and its derivatives into out[0:4]."""
    kind = b[0]
{base}


@njit(cache=True, error_model="numpy", _nrt=False)
def reference_derivatives(t, rp, out):
    """r(t) and its first three derivatives into out[0:4] (out has 12 rows; 4-11 are scratch)."""
    kind = rp[0]
    if kind < {float(n)!r}:
        _base(t, rp[0:{_BLOCK}], out[0:4])
        return
    _base(t, rp[{_HEAD}:{_HEAD + _BLOCK}], out[4:8])
    _base(t, rp[{_HEAD + _BLOCK}:{_HEAD + 2 * _BLOCK}], out[8:12])
{switch}
'''
