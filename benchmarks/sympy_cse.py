"""The open-loop right-hand side as a sympy user writes it: expressions, CSE, printed, numba.

The quaternion form's state equations (those of :mod:`benchmarks.numpy_model`'s module doc,
written here again as sympy expressions, not taken from the project's generator) have their
common subexpressions eliminated by ``sympy.cse`` and are printed as a scalar function
``rhs(x, u, p, out)`` that numba compiles. Two variants:

- ``parametric``: the airframe's numbers are symbols read from a vector ``p`` (what the fast
  path's kernels do, so that one compiled kernel serves every airframe of its rotor count);
- ``folded``: this airframe's numbers substituted before CSE, so that its zero and repeated
  entries (a diagonal inertia, symmetric rotors) fold away; one compile per airframe.

:func:`rk4_loop` is a plain RK4 loop on any such ``rhs`` (the fast path's own included), without
events, limits or saving: the loop a user of this baseline writes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import sympy as sp
from numba import njit
from sympy.printing.pycode import PythonCodePrinter

from trirotor.model.airframe import Airframe

__all__ = ["rhs_source", "rk4_loop", "sympy_rhs"]

_SYM3 = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _symmetric(values: list[Any]) -> sp.Matrix:
    M = sp.zeros(3, 3)
    for (i, j), v in zip(_SYM3, values, strict=True):
        M[i, j] = M[j, i] = v
    return M


def _parameters(airframe: Airframe) -> tuple[list[sp.Symbol], list[float]]:
    """The symbols of the parametric variant and this airframe's values for them."""
    J = np.asarray(airframe.inertia, dtype=float)
    Jinv = np.linalg.inv(J)
    D = np.asarray(airframe.body_drag, dtype=float)
    names = ["m", "g"] + [f"J{i}{j}" for i, j in _SYM3] + [f"Jinv{i}{j}" for i, j in _SYM3]
    names += [f"D{i}{j}" for i, j in _SYM3]
    values = [float(airframe.mass), float(airframe.gravity)]
    values += [J[i, j] for i, j in _SYM3] + [0.5 * (Jinv[i, j] + Jinv[j, i]) for i, j in _SYM3]
    values += [D[i, j] for i, j in _SYM3]
    for k, r in enumerate(airframe.rotors):
        a, pos = np.asarray(r.axis, dtype=float), np.asarray(r.position, dtype=float)
        names += [f"a{k}_{c}" for c in "xyz"] + [f"b{k}_{c}" for c in "xyz"]
        names += [f"kh{k}", f"Jp{k}", f"Dp{k}"]
        values += [*a, *np.cross(pos, a)]
        values += [float(r.handedness) * float(r.thrust_coefficient), float(r.spin_inertia)]
        values += [float(r.drag)]
    return list(sp.symbols(names)), values


def _equations(
    n: int, p: list[Any], reaction: str, rotor_drag: str
) -> tuple[list[sp.Symbol], list[sp.Symbol], list[sp.Expr]]:
    """(states, inputs, x_dot) of the quaternion form with parameters ``p`` (symbols or
    numbers, in the order of :func:`_parameters`)."""
    x = list(sp.symbols(f"x0:{13 + n}"))
    u = list(sp.symbols(f"u0:{n}"))
    m, g = p[0], p[1]
    J, Jinv, D = _symmetric(p[2:8]), _symmetric(p[8:14]), _symmetric(p[14:20])
    rotors = [p[20 + 9 * k : 29 + 9 * k] for k in range(n)]
    a = [sp.Matrix(r[0:3]) for r in rotors]
    b = [sp.Matrix(r[3:6]) for r in rotors]  # r_k x a_k
    kh, Jp, Dp = [r[6] for r in rotors], [r[7] for r in rotors], [r[8] for r in rotors]
    w0, w1, w2, w3 = x[6:10]
    omega = sp.Matrix(x[10:13])
    Omega = x[13:]
    s2 = w0**2 + w1**2 + w2**2 + w3**2
    q = 2 / s2
    R = sp.Matrix(
        [
            [1 - q * (w2**2 + w3**2), q * (w1 * w2 - w0 * w3), q * (w1 * w3 + w0 * w2)],
            [q * (w1 * w2 + w0 * w3), 1 - q * (w1**2 + w3**2), q * (w2 * w3 - w0 * w1)],
            [q * (w1 * w3 - w0 * w2), q * (w2 * w3 + w0 * w1), 1 - q * (w1**2 + w2**2)],
        ]
    )
    spin = [Omega[k] + a[k].dot(omega) for k in range(n)]  # absolute spin rates
    F = [kh[k] * Omega[k] * sp.Abs(Omega[k]) for k in range(n)]
    H = J * omega + sum((a[k] * (Jp[k] * spin[k]) for k in range(n)), sp.zeros(3, 1))
    d = [Dp[k] * (spin[k] if rotor_drag == "absolute" else Omega[k]) for k in range(n)]
    c = 2 if reaction == "paper" else 1
    moment = -D * omega - omega.cross(H)
    for k in range(n):
        moment += b[k] * F[k] - a[k] * (c * u[k])
        if rotor_drag == "relative":
            moment += a[k] * d[k]
    omega_dot = Jinv * moment
    thrust = sum((a[k] * F[k] for k in range(n)), sp.zeros(3, 1))
    acc = R * thrust / m - sp.Matrix([0, 0, g])
    k_e = s2 - 1
    e_dot = [
        (-w1 * x[10] - w2 * x[11] - w3 * x[12]) / 2 - k_e * w0,
        (w0 * x[10] - w3 * x[11] + w2 * x[12]) / 2 - k_e * w1,
        (w3 * x[10] + w0 * x[11] - w1 * x[12]) / 2 - k_e * w2,
        (-w2 * x[10] + w1 * x[11] + w0 * x[12]) / 2 - k_e * w3,
    ]
    Omega_dot = [(u[k] - d[k]) / Jp[k] - a[k].dot(omega_dot) for k in range(n)]
    return x, u, [*x[3:6], *acc, *e_dot, *omega_dot, *Omega_dot]


def rhs_source(
    airframe: Airframe, *, folded: bool, reaction: str = "physical", rotor_drag: str = "absolute"
) -> tuple[str, np.ndarray]:
    """(Python source of ``rhs(x, u, p, out)``, the vector p it reads; empty when folded)."""
    symbols, values = _parameters(airframe)
    params = values if folded else symbols
    x, u, rhs = _equations(airframe.n_rotors, params, reaction, rotor_drag)
    replacements, reduced = sp.cse(rhs)
    printer = PythonCodePrinter({"standard": "python3"})
    lines = ["def rhs(x, u, p, out):"]
    lines += [f"    {s} = x[{i}]" for i, s in enumerate(x)]
    lines += [f"    {s} = u[{i}]" for i, s in enumerate(u)]
    if not folded:
        lines += [f"    {s} = p[{i}]" for i, s in enumerate(symbols)]
    lines += [f"    {s} = {printer.doprint(e)}" for s, e in replacements]
    lines += [f"    out[{i}] = {printer.doprint(e)}" for i, e in enumerate(reduced)]
    p = np.zeros(0) if folded else np.asarray(values, dtype=np.float64)
    return "\n".join(lines) + "\n", p


def sympy_rhs(
    airframe: Airframe, *, folded: bool, compiled: bool = True, **conventions: str
) -> tuple[Callable[..., None], np.ndarray]:
    """(``rhs(x, u, p, out)``, its p): :func:`rhs_source` executed, and compiled by numba
    unless ``compiled`` is False (the plain Python function, for checking it)."""
    source, p = rhs_source(airframe, folded=folded, **conventions)
    namespace: dict[str, Any] = {"math": math}
    exec(compile(source, "<sympy-cse rhs>", "exec"), namespace)  # our own source
    rhs = namespace["rhs"]
    return (njit(error_model="numpy")(rhs) if compiled else rhs), p


def rk4_loop(rhs: Callable[..., None]) -> Callable[..., np.ndarray]:
    """``loop(x0, u, p, dt, steps)``: the final state of ``steps`` plain RK4 steps of ``rhs`` at
    constant torques u (numba; compiled on its first call)."""

    @njit(error_model="numpy")
    def loop(x0, u, p, dt, steps):  # pragma: no cover (numba)
        x = x0.copy()
        m = x.shape[0]
        k1, k2, k3, k4, y = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
        for _ in range(steps):
            rhs(x, u, p, k1)
            for i in range(m):
                y[i] = x[i] + 0.5 * dt * k1[i]
            rhs(y, u, p, k2)
            for i in range(m):
                y[i] = x[i] + 0.5 * dt * k2[i]
            rhs(y, u, p, k3)
            for i in range(m):
                y[i] = x[i] + dt * k3[i]
            rhs(y, u, p, k4)
            for i in range(m):
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        return x

    return loop
