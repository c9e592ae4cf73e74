"""The quaternion-form state equations as a staged sympy program, for code generation.

Same Newton-Euler physics as :class:`trirotor.model.dynamics.QuaternionModel` (paper Eq. 10-14 in
Newton-Euler form, Eq. 19-22 for the state, Eq. 20 for the norm-restoring quaternion term), with
every airframe number a symbol of the parameter vector p (:mod:`trirotor.model.parameters`).
With A = [a_1 ... a_n], s = Omega + A^T omega, F_i = k_i h_i Omega_i |Omega_i| (Eq. 4):

    xi_ddot    = R(e) A F / m - g e_z
    J_r w_dot  = sum_i (r_i x a_i) F_i - D_r w - w x (J_r w + A J_p s) [+ A d] - c A tau
    Omega_dot  = (tau - d) / J_p - A^T w_dot
    e_dot      = E(e) w / 2 - (e^T e - 1) e

with d = D_p s (absolute rotor drag, Eq. 13) or D_p Omega (relative, Eq. 1; then + A d), c = 1
(physical reaction) or 2 (paper Eq. 2).

The equations are kept as a *program*: named intermediate quantities (thrusts, spin rates,
angular momentum, R, ...) in order, then the outputs in terms of them. That keeps the structure
sympy would otherwise multiply out, so the generated code costs what hand-written code would.
The output-zeroing terms of the position output h = xi - r(t) (paper Eq. 31-36) are Lie
derivatives of that program, taken in forward mode through the intermediates:
y'' = xi_ddot(x) - r'', y''' = L_f xi_ddot + (L_g xi_ddot) tau - r''' = beta_0 + alpha tau - r'''.
Along the drift the rate of R(e) is given as R [omega_r]x (Eq. 19-20) instead of being
differentiated through the quaternion formula and the norm-restoring term, which cancel to it.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from trirotor.model.algebra import sym as sym_xp
from trirotor.model.conventions import Conventions, Reaction, RotorDrag
from trirotor.model.parameters import ROTOR_FIELDS, SCALAR_FIELDS
from trirotor.model.rotation import (
    quaternion_rate_matrix,
    rotation_matrix_from_quaternion,
    skew,
)

__all__ = [
    "Program",
    "SymbolicModel",
    "lie_derivative",
    "output_terms",
    "position_terms",
    "symbolic_model",
]

Assignment = tuple[sp.Symbol, sp.Expr]


@dataclass(frozen=True)
class Program:
    """Assignments ``symbol = expression`` in evaluation order, then output expressions."""

    assignments: tuple[Assignment, ...]
    outputs: tuple[sp.Expr, ...]

    def flattened(self) -> list[sp.Expr]:
        """The outputs with every intermediate substituted (for checks, not for code)."""
        values: dict[sp.Symbol, sp.Expr] = {}
        for s, e in self.assignments:
            values[s] = e.xreplace(values)
        return [o.xreplace(values) for o in self.outputs]


class _Builder:
    """Collects assignments; ``let`` names an expression and returns its symbol."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self.assignments: list[Assignment] = []

    def let(self, name: str, expr: sp.Expr) -> sp.Expr:
        expr = sp.sympify(expr)
        if expr.is_Atom:
            return expr
        s = sp.Symbol(f"{self.prefix}{name}", real=True)
        self.assignments.append((s, expr))
        return s

    def let_vector(self, name: str, exprs: Sequence[sp.Expr]) -> sp.Matrix:
        return sp.Matrix([self.let(f"{name}{i}", e) for i, e in enumerate(exprs)])


def lie_derivative(
    program: Program,
    tangent: Mapping[sp.Symbol, sp.Expr],
    prefix: str,
    known: dict[sp.Symbol, sp.Expr] | None = None,
) -> Program:
    """Forward-mode derivative of ``program`` along ``tangent`` (symbol -> its rate).

    The result's assignments are the program's followed by one rate per intermediate that
    depends on the tangent's symbols; its outputs are the rates of the program's outputs.
    d|O|/dO = sign(O) is written |O| / O, which cancels in O |O| (the thrust, Eq. 4).
    The tangent may also give the rate of an intermediate, for an identity its expression
    would reach only after simplification; that expression is then not differentiated.
    ``known``, if given, holds rates of intermediates from an earlier pass along the same
    tangent; it is read and extended with this pass's rates.
    """
    rates: dict[sp.Symbol, sp.Expr] = {s: sp.sympify(v) for s, v in tangent.items() if v != 0}
    given = set(tangent)
    if known is not None:
        rates.update(known)
        given |= set(known)
    builder = _Builder(prefix)

    def rate(expr: sp.Expr) -> sp.Expr:
        terms = [sp.diff(expr, a) * rates[a] for a in expr.free_symbols if a in rates]
        total = sp.Add(*terms)
        signs = {sg: sp.Abs(sg.args[0]) / sg.args[0] for sg in total.atoms(sp.sign)}
        return total.xreplace(signs) if signs else total

    for s, e in program.assignments:
        if s in given:
            continue
        r = rate(e)
        if r != 0:
            rates[s] = builder.let(s.name, r)
    if known is not None:
        known.update({s: r for s, r in rates.items() if s not in tangent})
    return Program(
        assignments=program.assignments + tuple(builder.assignments),
        outputs=tuple(rate(o) for o in program.outputs),
    )


@dataclass(frozen=True)
class SymbolicModel:
    """F(x, u; p) as a sympy program, with the drift and input columns output terms need.

    Attributes:
        state: the 13 + n state symbols [xi, xi_dot, e, omega_r, Omega].
        inputs: the n motor-torque symbols.
        parameters: the symbols of p (order of :func:`~trirotor.model.parameters.parameter_names`).
        rhs: program of x_dot = F(x, u; p), 13 + n outputs.
    """

    n_rotors: int
    reaction: Reaction
    rotor_drag: RotorDrag
    state: tuple[sp.Symbol, ...]
    inputs: tuple[sp.Symbol, ...]
    parameters: tuple[sp.Symbol, ...]
    rhs: Program
    drift: Program
    """f(x) = F(x, 0): the drift's intermediates, then its 13 + n outputs (named symbols)."""
    rotation: tuple[sp.Symbol, ...]
    """The 9 intermediates of R(e) in ``drift`` (row major); along f, R_dot = R [omega_r]x."""
    input_columns: tuple[tuple[sp.Expr, ...], ...]
    """g_k = dF/du_k, k = 1..n, in the state symbols (the model is affine in u)."""


def _sym_matrix(sym: Mapping[str, sp.Symbol], name: str) -> sp.Matrix:
    s = {k: sym[f"{name}_{k}"] for k in ("xx", "yy", "zz", "xy", "xz", "yz")}
    return sp.Matrix(
        [[s["xx"], s["xy"], s["xz"]], [s["xy"], s["yy"], s["yz"]], [s["xz"], s["yz"], s["zz"]]]
    )


def _equations(
    b: _Builder,
    sym: Mapping[str, sp.Symbol],
    x: Sequence[sp.Symbol],
    tau: sp.Matrix,
    n: int,
    reaction: Reaction,
    rotor_drag: RotorDrag,
) -> tuple[list[sp.Expr], list[sp.Expr], sp.Matrix]:
    """(x_dot, xi_ddot, R) as expressions over the builder's intermediates."""
    xi_dot = sp.Matrix(x[3:6])
    e = sp.Matrix(x[6:10])
    w = sp.Matrix(x[10:13])
    Omega = sp.Matrix(x[13:])

    def rotor(field: str, i: int) -> sp.Symbol:
        return sym[f"{field}_{i + 1}"]

    A = sp.Matrix([[rotor(c, i) for i in range(n)] for c in ("ax", "ay", "az")])  # 3 x n
    arms = sp.Matrix([[rotor(c, i) for i in range(n)] for c in ("mx", "my", "mz")])
    J, Jinv, Dr = _sym_matrix(sym, "J"), _sym_matrix(sym, "Jinv"), _sym_matrix(sym, "Dr")
    Jp = sp.Matrix([rotor("Jp", i) for i in range(n)])
    inv_Jp = sp.Matrix([rotor("inv_Jp", i) for i in range(n)])
    Dp = sp.Matrix([rotor("Dp", i) for i in range(n)])

    s = b.let_vector("s", Omega + A.T * w)  # absolute spin rates
    F = b.let_vector("F", [rotor("kh", i) * Omega[i] * sp.Abs(Omega[i]) for i in range(n)])
    H = b.let_vector("H", J * w + A * Jp.multiply_elementwise(s))
    if rotor_drag == "absolute":
        d = b.let_vector("d", Dp.multiply_elementwise(s))
        moment = arms * F - Dr * w - w.cross(H)
    else:
        d = b.let_vector("d", Dp.multiply_elementwise(Omega))
        moment = arms * F - Dr * w - w.cross(H) + A * d
    c = 2 if reaction == "paper" else 1
    w_dot = b.let_vector("wd", Jinv * b.let_vector("M", moment - c * A * tau))
    Omega_dot = (tau - d).multiply_elementwise(inv_Jp) - A.T * w_dot
    # Eq. 19-20 as trirotor.model.rotation writes them (R homogeneous: orthogonal for e != 0)
    n2 = b.let("n2", (e.T * e)[0])
    quaternion = np.array(list(e), dtype=object)
    R_e = rotation_matrix_from_quaternion(quaternion, sym_xp)
    R_e = [entry.xreplace({(e.T * e)[0]: n2}) for entry in R_e.ravel()]
    R = sp.Matrix(3, 3, list(b.let_vector("R", R_e)))
    AF = b.let_vector("AF", A * F)
    acceleration = R * AF * sym["inv_m"] - sp.Matrix([0, 0, sym["g"]])
    E = sp.Matrix(quaternion_rate_matrix(quaternion, sym_xp).tolist())
    e_dot = E * w / 2 - (n2 - 1) * e  # Eq. 20
    rhs = [*xi_dot, *acceleration, *e_dot, *w_dot, *Omega_dot]
    return rhs, list(acceleration), R


@functools.cache
def symbolic_model(n_rotors: int, reaction: Reaction, rotor_drag: RotorDrag) -> SymbolicModel:
    """Derive F(x, u; p), its drift and its input columns for ``n_rotors`` rotors."""
    if n_rotors < 1:
        raise ValueError(f"n_rotors: must be >= 1, got {n_rotors}")
    Conventions(reaction, rotor_drag)  # raises, naming the field and the valid values
    n = n_rotors
    names = list(SCALAR_FIELDS) + [f"{f}_{i + 1}" for i in range(n) for f in ROTOR_FIELDS]
    params = tuple(sp.Symbol(f"p_{name}", real=True) for name in names)
    sym = dict(zip(names, params, strict=True))
    state = tuple(sp.symbols(f"x_0:{13 + n}", real=True))
    tau = sp.Matrix(sp.symbols(f"u_0:{n}", real=True))

    b = _Builder("z_")
    rhs, _, _ = _equations(b, sym, state, tau, n, reaction, rotor_drag)
    rhs_program = Program(tuple(b.assignments), tuple(rhs))

    # Drift f(x) = F(x, 0) and input columns g_k = dF/du_k (the model is affine in u).
    b0 = _Builder("y_")
    drift, _, R = _equations(b0, sym, state, sp.zeros(n, 1), n, reaction, rotor_drag)
    columns = [
        tuple(lie_derivative(rhs_program, {tau[k]: 1}, f"g{k}_").flattened()) for k in range(n)
    ]
    f = b0.let_vector("f", drift)
    return SymbolicModel(
        n_rotors=n,
        reaction=reaction,
        rotor_drag=rotor_drag,
        state=state,
        inputs=tuple(tau),
        parameters=params,
        rhs=rhs_program,
        drift=Program(tuple(b0.assignments), tuple(f)),
        rotation=tuple(R),
        input_columns=tuple(columns),
    )


def output_terms(
    model: SymbolicModel,
    h: Sequence[sp.Expr],
    degrees: Sequence[int],
    t: sp.Symbol,
    signals: Mapping[sp.Symbol, sp.Expr],
    prefix: str,
) -> Program:
    """sigma, beta and alpha of an output h(t, x) as a program (paper Eq. 31-36).

    h may depend on t and on signals whose rates ``signals`` gives (a reference's r, r', ...:
    r -> r'). L_f^k h are forward-mode derivatives along the drift, with t at rate 1 and R_dot =
    R [omega_r]x; alpha_ij = L_g_j L_f^(r_i - 1) h_i. Outputs: sigma (sum r, chain by chain),
    beta (p), alpha (p x n, row major).
    """
    n = model.n_rotors
    x = model.state
    R = sp.Matrix(3, 3, list(model.rotation))
    R_dot = R * sp.Matrix(skew(np.array(x[10:13], dtype=object), sym_xp).tolist())
    tangent = {**dict(zip(x, model.drift.outputs, strict=True)), t: sp.Integer(1), **signals}
    tangent |= dict(zip(model.rotation, R_dot, strict=True))
    top = max(degrees)
    program = Program(model.drift.assignments, tuple(sp.sympify(e) for e in h))
    levels, programs, known = [list(program.outputs)], [program], {}
    for k in range(top):
        program = lie_derivative(program, tangent, f"{prefix}f{k}_", known)
        levels.append(list(program.outputs))
        programs.append(program)
    assignments = list(program.assignments)
    seen = {s for s, _ in assignments}
    alpha = []
    for i, r in enumerate(degrees):
        base = Program(programs[r - 1].assignments, (levels[r - 1][i],))
        for j in range(n):
            g = dict(zip(x, model.input_columns[j], strict=True))
            column = lie_derivative(base, g, f"{prefix}g{i}{j}_")
            assignments += [(s, e) for s, e in column.assignments if s not in seen]
            seen |= {s for s, _ in column.assignments}
            alpha.append(column.outputs[0])
    sigma = [levels[k][i] for i, r in enumerate(degrees) for k in range(r)]
    beta = [levels[r][i] for i, r in enumerate(degrees)]
    return Program(tuple(assignments), (*sigma, *beta, *alpha))


def position_terms(model: SymbolicModel) -> Program:
    """The terms of the position output h = xi by :func:`output_terms`, outputs [xi_ddot(x)
    (3), beta_0 = L_f xi_ddot (3), alpha = L_g xi_ddot (3 x n, row major)]: y''' = beta_0 -
    r''' + alpha u for h = xi - r (paper Eq. 35)."""
    n = model.n_rotors
    terms = output_terms(model, model.state[0:3], (3, 3, 3), sp.Symbol("t", real=True), {}, "P")
    sigma, beta, alpha = terms.outputs[:9], terms.outputs[9:12], terms.outputs[12 : 12 + 3 * n]
    return Program(terms.assignments, (*sigma[2::3], *beta, *alpha))
