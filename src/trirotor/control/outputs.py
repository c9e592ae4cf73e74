"""Outputs h(t, x) for output zeroing: the position error (paper Eq. 43-45) and any output given
symbolically.

An output is written once against an array namespace, ``h(xp, t, x, r, R)`` with r the position
of its reference (None without one) and R the rotation matrix of the attitude (Eq. 19), so JAX
runs it (and differentiates it by autodiff) and the fast path traces it (and differentiates it
symbolically through the generated model, where R changes at R [omega_r]x along the drift).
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

from trirotor.control.references import Reference, SetPoint
from trirotor.model.algebra import is_symbolic
from trirotor.model.rotation import rotation_matrix_from_quaternion

__all__ = ["PositionOutput", "StateSymbols", "SymbolicOutput", "state_symbols"]


class PositionOutput(eqx.Module):
    """h(t, x) = xi - r(t): position error to a reference (paper Eq. 43-44)."""

    reference: Reference

    def h(self, xp: Any, t: Any, x: Any, r: Any, R: Any = None) -> Any:
        return x[0:3] - r

    def __call__(self, t: Array, x: Array) -> Array:
        return self.h(jnp, t, x, self.reference(t))

    def structural(self) -> PositionOutput:
        """The output with a fixed reference: the same relative degree at every (t, x), since
        r(t) does not depend on x (L_g L_f^k (xi - r) = L_g L_f^k xi), and one compiled
        relative-degree search for every reference class."""
        return PositionOutput(SetPoint(jnp.zeros(3)))


@dataclass(frozen=True)
class StateSymbols:
    """Sympy symbols of time, the quaternion state (paper Eq. 19-22) and the rotation matrix,
    to write outputs with.

    ``xi`` position (m), ``v`` velocity (m/s), ``e`` quaternion (scalar first), ``omega`` body
    rates (rad/s), ``Omega`` rotor speeds (rad/s), ``R`` the 3 x 3 rotation matrix of e (body to
    inertial, Eq. 19) and ``euler`` the ZYX angles (phi, theta, psi) from R (Eq. 6). Attitude
    outputs written through R cost the generated kernels no more than the position output.
    """

    t: sp.Symbol
    state: tuple[sp.Symbol, ...]
    rotation: tuple[sp.Symbol, ...]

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
    def R(self) -> sp.Matrix:
        return sp.Matrix(3, 3, self.rotation)

    @property
    def euler(self) -> tuple[sp.Expr, ...]:
        """(phi, theta, psi) of R = Rz(psi) Ry(theta) Rx(phi), theta in [-pi/2, pi/2]."""
        R = self.R
        theta = sp.asin(sp.Min(sp.Max(-R[2, 0], -1), 1))
        return sp.atan2(R[2, 1], R[2, 2]), theta, sp.atan2(R[1, 0], R[0, 0])


def state_symbols(n_rotors: int) -> StateSymbols:
    """The symbols t, x = [xi, xi_dot, e, omega_r, Omega] and R of a vehicle with n rotors."""
    names = ["x", "y", "z", "vx", "vy", "vz", "e0", "e1", "e2", "e3", "wx", "wy", "wz"]
    names += [f"Omega{i + 1}" for i in range(n_rotors)]
    rotation = tuple(sp.Symbol(f"R{i}{j}", real=True) for i in range(3) for j in range(3))
    return StateSymbols(
        sp.Symbol("t", real=True), tuple(sp.Symbol(n, real=True) for n in names), rotation
    )


class SymbolicOutput(eqx.Module):
    """An output given by sympy expressions in t, the state and R of :func:`state_symbols`.

    Example (altitude and two attitude angles; relative degree (3, 2, 2) from motor torque)::

        s = state_symbols(3)
        phi, theta, _ = s.euler
        h = SymbolicOutput([s.xi[2] - 1.0, phi, theta], s)
    """

    expressions: tuple[sp.Expr, ...] = eqx.field(static=True)
    symbols: StateSymbols = eqx.field(static=True)

    def __init__(self, expressions: Sequence[Any], symbols: StateSymbols):
        exprs = tuple(sp.sympify(e) for e in expressions)
        allowed = {symbols.t, *symbols.state, *symbols.rotation}
        for i, e in enumerate(exprs):
            extra = e.free_symbols - allowed
            if extra:
                raise ValueError(
                    f"expressions[{i}]: unknown symbols {sorted(map(str, extra))}; use t, the "
                    "state symbols and R of state_symbols(n_rotors)"
                )
        self.expressions, self.symbols = exprs, symbols

    def h(self, xp: Any, t: Any, x: Any, r: Any, R: Any = None) -> Any:
        if R is None:
            R = rotation_matrix_from_quaternion(x[6:10], xp)
        if is_symbolic(xp):
            values = dict(zip(self.symbols.state, list(x), strict=True)) | {self.symbols.t: t}
            values |= dict(zip(self.symbols.rotation, np.ravel(R), strict=True))
            return np.array([e.xreplace(values) for e in self.expressions], dtype=object)
        return _lambdified(self.expressions, self.symbols)(t, x, R)

    def __call__(self, t: Array, x: Array) -> Array:
        return self.h(jnp, t, x, None)

    def structural(self) -> SymbolicOutput:
        """Itself (it has no reference): see :meth:`PositionOutput.structural`."""
        return self


_LAMBDIFIED: dict[tuple, Any] = {}


def _lambdified(expressions: tuple[sp.Expr, ...], symbols: StateSymbols):
    key = (expressions, symbols)
    if key not in _LAMBDIFIED:
        arguments = (symbols.t, symbols.state, symbols.rotation)
        f = sp.lambdify(arguments, list(expressions), modules="jax", cse=True)

        def h(t: Array, x: Array, R: Array) -> Array:  # constants broadcast to t's dtype
            values = f(t, x, jnp.ravel(R))
            return jnp.stack([jnp.asarray(v, dtype=float) + 0.0 * t for v in values])

        _LAMBDIFIED[key] = h
    return _LAMBDIFIED[key]
