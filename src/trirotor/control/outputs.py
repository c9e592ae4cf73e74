"""Outputs h(t, x) for output zeroing: the position error (paper Eq. 43-45) and any output given
symbolically.

An output is written once against an array namespace, ``h(xp, t, x, r)`` with r the position of
its reference (None without one), so JAX runs it (and differentiates it by autodiff) and the fast
path traces it (and differentiates it symbolically through the generated model).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import sympy as sp
from jaxtyping import Array

from trirotor.control.references import Reference
from trirotor.model.algebra import is_symbolic
from trirotor.model.rotation import euler_from_quaternion

__all__ = ["PositionOutput", "StateSymbols", "SymbolicOutput", "state_symbols"]


class PositionOutput(eqx.Module):
    """h(t, x) = xi - r(t): position error to a reference (paper Eq. 43-44)."""

    reference: Reference

    def h(self, xp: Any, t: Any, x: Any, r: Any) -> Any:
        return x[0:3] - r

    def __call__(self, t: Array, x: Array) -> Array:
        return self.h(jnp, t, x, self.reference(t))


@dataclass(frozen=True)
class StateSymbols:
    """Sympy symbols of the quaternion state (paper Eq. 19-22) and of time, to write outputs.

    ``xi`` position (m), ``v`` velocity (m/s), ``e`` quaternion (scalar first), ``omega`` body
    rates (rad/s), ``Omega`` rotor speeds (rad/s); ``euler`` the ZYX angles (phi, theta, psi) of
    e as expressions (Eq. 6).
    """

    t: sp.Symbol
    state: tuple[sp.Symbol, ...]

    @property
    def xi(self) -> tuple[sp.Symbol, ...]:
        return self.state[0:3]

    @property
    def v(self) -> tuple[sp.Symbol, ...]:
        return self.state[3:6]

    @property
    def e(self) -> tuple[sp.Symbol, ...]:
        return self.state[6:10]

    @property
    def omega(self) -> tuple[sp.Symbol, ...]:
        return self.state[10:13]

    @property
    def Omega(self) -> tuple[sp.Symbol, ...]:
        return self.state[13:]

    @property
    def euler(self) -> tuple[sp.Expr, ...]:
        from trirotor.model.algebra import sym

        return tuple(euler_from_quaternion(np.array(self.e, dtype=object), sym))


def state_symbols(n_rotors: int) -> StateSymbols:
    """The symbols t and x = [xi, xi_dot, e, omega_r, Omega] of a vehicle with n rotors."""
    names = ["x", "y", "z", "vx", "vy", "vz", "e0", "e1", "e2", "e3", "wx", "wy", "wz"]
    names += [f"Omega{i + 1}" for i in range(n_rotors)]
    return StateSymbols(sp.Symbol("t", real=True), tuple(sp.Symbol(n, real=True) for n in names))


class SymbolicOutput(eqx.Module):
    """An output given by sympy expressions in t and the state symbols of :func:`state_symbols`.

    Example (altitude and two attitude angles; relative degree (3, 2, 2) from motor torque)::

        s = state_symbols(3)
        h = SymbolicOutput([s.xi[2] - 1.0, s.euler[0], s.euler[1]], s)
    """

    expressions: tuple[sp.Expr, ...] = eqx.field(static=True)
    symbols: StateSymbols = eqx.field(static=True)

    def __init__(self, expressions: Sequence[Any], symbols: StateSymbols):
        exprs = tuple(sp.sympify(e) for e in expressions)
        allowed = {symbols.t, *symbols.state}
        for i, e in enumerate(exprs):
            extra = e.free_symbols - allowed
            if extra:
                raise ValueError(
                    f"expressions[{i}]: unknown symbols {sorted(map(str, extra))}; use t and the "
                    "state symbols of state_symbols(n_rotors)"
                )
        self.expressions, self.symbols = exprs, symbols

    def _function(self):
        return _lambdified(self.expressions, self.symbols)

    def h(self, xp: Any, t: Any, x: Any, r: Any) -> Any:
        if is_symbolic(xp):
            values = dict(zip(self.symbols.state, list(x), strict=True)) | {self.symbols.t: t}
            return np.array([e.xreplace(values) for e in self.expressions], dtype=object)
        return self._function()(t, x)

    def __call__(self, t: Array, x: Array) -> Array:
        return self.h(jnp, t, x, None)


_LAMBDIFIED: dict[tuple, Any] = {}


def _lambdified(expressions: tuple[sp.Expr, ...], symbols: StateSymbols):
    key = (expressions, symbols)
    if key not in _LAMBDIFIED:
        f = sp.lambdify((symbols.t, symbols.state), list(expressions), modules="jax", cse=True)

        def h(t: Array, x: Array) -> Array:  # constants broadcast to t's dtype
            return jnp.stack([jnp.asarray(v, dtype=float) + 0.0 * t for v in f(t, x)])

        _LAMBDIFIED[key] = h
    return _LAMBDIFIED[key]
