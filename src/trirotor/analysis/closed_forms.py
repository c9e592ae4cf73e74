"""Closed forms of the symmetric trirotor's spinning hover, derived with sympy (paper Eq. 26, 29).

The symmetric trirotor has the paper's layout (Eq. 2), J_r = j I, D_r = d_r I and identical
rotors. By its cyclic symmetry the upright attitude (phi = pi/4, theta = -atan(1/sqrt(2)): the body
diagonal vertical) with equal rotor speeds is a candidate; substituting it into the symbolic
Newton-Euler equations of :mod:`trirotor.model.newton_euler` (not the numeric model) gives the
rotor speed from the vertical force balance, the yaw rate from the moment balance and the torque
from the rotor equation. Setting the yaw rate to zero gives the condition on k for a non-spinning
equilibrium, the paper's Eq. 26. The Lagrangian derivation (:mod:`trirotor.model.symbolic`) is an
independent check of the same balance (tests/twins).
"""

from __future__ import annotations

import functools
import threading
from dataclasses import dataclass

import numpy as np
import sympy as sp

from trirotor.model.airframe import Airframe
from trirotor.model.algebra import sym as sym_xp
from trirotor.model.dynamics import Reaction, RotorDrag
from trirotor.model.newton_euler import symbolic_model
from trirotor.model.rotation import rotation_matrix_from_euler
from trirotor.model.symbolic import has_trirotor_layout, trirotor_layout

__all__ = [
    "PaperComparison",
    "TrirotorClosedForm",
    "compare_with_paper",
    "paper_equations",
    "trirotor_closed_form",
]

m, g, l, k, j, d_r, J_p, D_p = sp.symbols("m g l k j d_r J_p D_p", positive=True)
Omega, psi_dot, tau = sp.symbols("Omega^* dot{psi}^* tau^*", real=True)
UPRIGHT = (sp.pi / 4, -sp.atan(1 / sp.sqrt(2)))


@dataclass(frozen=True)
class TrirotorClosedForm:
    """Omega*, psi_dot*, tau* of the upright spinning hover, and the non-spinning condition."""

    reaction: Reaction
    rotor_drag: RotorDrag
    rotor_speed: sp.Expr
    yaw_rate: sp.Expr
    torque: sp.Expr
    hover_condition: sp.Expr | None
    """k for which psi_dot* = 0 (a true equilibrium exists), or None if no k gives one."""

    def evaluate(self, airframe: Airframe) -> dict[str, float]:
        """Numbers for a symmetric trirotor airframe (raises ValueError for any other)."""
        values = symmetric_parameters(airframe)
        out = {
            "rotor_speed": _real(self.rotor_speed, values, "rotor_speed"),
            "yaw_rate": _real(self.yaw_rate, values, "yaw_rate"),
            "torque": _real(self.torque, values, "torque"),
        }
        if self.hover_condition is not None:
            out["hover_thrust_coefficient"] = _real(
                self.hover_condition, values, "hover_thrust_coefficient"
            )
        return out


def _real(expr: sp.Expr, values: dict[sp.Symbol, float], name: str) -> float:
    """A closed form's value, or ValueError when it is not a finite real number here (e.g.
    Omega* = sqrt(m g / (c k)) with k = 0)."""
    value = sp.N(expr.subs(values))
    if not (value.is_real and value.is_finite):
        raise ValueError(
            f"closed forms: {name} = {value} is not a finite real number for this airframe "
            "(a zero thrust coefficient or drag has no hover)"
        )
    return float(value)


def symmetric_parameters(airframe: Airframe) -> dict[sp.Symbol, float]:
    """Values of (m, g, l, k, j, d_r, J_p, D_p) for a symmetric trirotor."""
    J, D = np.asarray(airframe.inertia), np.asarray(airframe.body_drag)
    rotor = airframe.rotors[0]
    same = all(
        float(r.thrust_coefficient) == float(rotor.thrust_coefficient)
        and float(r.spin_inertia) == float(rotor.spin_inertia)
        and float(r.drag) == float(rotor.drag)
        for r in airframe.rotors
    )
    if not (
        has_trirotor_layout(airframe)
        and same
        and np.allclose(J, J[0, 0] * np.eye(3), rtol=1e-12, atol=0)
        and np.allclose(D, D[0, 0] * np.eye(3), rtol=1e-12, atol=0)
    ):
        raise ValueError(
            "airframe: closed forms need the symmetric trirotor (paper layout, identical rotors, "
            "isotropic J_r and D_r)"
        )
    return {
        m: float(airframe.mass),
        g: float(airframe.gravity),
        l: float(rotor.position[0]),
        k: float(rotor.thrust_coefficient),
        j: float(J[0, 0]),
        d_r: float(D[0, 0]),
        J_p: float(rotor.spin_inertia),
        D_p: float(rotor.drag),
    }


def _exact(expr: sp.Expr) -> sp.Expr:
    """``expr`` with its floats (the model's 2.0, 0.5, ...) as the rationals they equal exactly."""
    return expr.xreplace({f: sp.Rational(float(f)) for f in expr.atoms(sp.Float)})


def _trirotor_values(reaction: Reaction, rotor_drag: RotorDrag) -> dict[sp.Symbol, sp.Expr]:
    """The symmetric trirotor's parameters and its upright spinning state (Omega_i = Omega*,
    omega_r = psi_dot* R^T e_z, torques tau*) for the symbols of the Newton-Euler model; R(e)
    is given by its intermediates (the quaternion itself then enters nothing used here)."""
    model = symbolic_model(3, reaction, rotor_drag)
    p = {s.name.removeprefix("p_"): s for s in model.parameters}
    values: dict[sp.Symbol, sp.Expr] = {p["m"]: m, p["inv_m"]: 1 / m, p["g"]: g}
    for name, value in (("J", j), ("Jinv", 1 / j), ("Dr", d_r)):
        for axes in ("xx", "yy", "zz"):
            values[p[f"{name}_{axes}"]] = value
        for axes in ("xy", "xz", "yz"):
            values[p[f"{name}_{axes}"]] = sp.Integer(0)
    positions, axes_ = trirotor_layout(l)
    for i in range(3):
        r, a = sp.Matrix(positions[i]), sp.Matrix(axes_[i])
        fields = {"r": r, "a": a, "m": r.cross(a)}
        for prefix, vector in fields.items():
            for c, value in zip("xyz", vector, strict=True):
                values[p[f"{prefix}{c}_{i + 1}"]] = value
        rotor = {"kh": k, "Jp": J_p, "inv_Jp": 1 / J_p, "Dp": D_p}  # right-handed: kh = k
        values.update({p[f"{name}_{i + 1}"]: value for name, value in rotor.items()})
    R = sp.Matrix(rotation_matrix_from_euler(np.array([*UPRIGHT, 0], dtype=object), sym_xp))
    values.update(dict(zip(model.rotation, R, strict=True)))  # R(e) at the upright attitude
    vertical = R.T * sp.Matrix([0, 0, 1])  # body components of e_z: (1, 1, 1) / sqrt(3)
    x = model.state
    values.update(dict(zip(x[:6], [sp.Integer(0)] * 6, strict=True)))
    values.update(dict(zip(x[10:13], psi_dot * vertical, strict=True)))
    values.update(dict.fromkeys(x[13:], Omega))
    values.update(dict.fromkeys(model.inputs, tau))
    return values


_DERIVING = threading.Lock()


def trirotor_closed_form(
    reaction: Reaction = "physical", rotor_drag: RotorDrag = "absolute"
) -> TrirotorClosedForm:
    """Derive the closed forms from the Newton-Euler model in the given conventions (once per
    process; a caller in another thread waits for a derivation under way)."""
    with _DERIVING:
        return _derive(reaction, rotor_drag)


@functools.cache
def _derive(reaction: Reaction, rotor_drag: RotorDrag) -> TrirotorClosedForm:
    model = symbolic_model(3, reaction, rotor_drag)
    values = _trirotor_values(reaction, rotor_drag)
    for s, e in model.drift.assignments:  # the drift's intermediates at the hover, in order
        if s not in values:  # left unsimplified: expanded below, simplified once at the end
            values[s] = _exact(e).xreplace(values)
    x_dot = [
        sp.expand(_exact(f).xreplace(values))
        + sum(_exact(g[i]).xreplace(values) for g in model.input_columns) * tau
        for i, f in enumerate(model.drift.outputs)
    ]
    # xi_ddot = 0, omega_dot = 0, Omega_dot = 0; rotor speeds positive (thrust up)
    balance = x_dot[3:6] + x_dot[10:13] + x_dot[13:16]
    equations = [sp.expand(e.subs(sp.Abs(Omega), Omega)) for e in balance]
    equations = [e for e in equations if e != 0]
    vertical = next(e for e in equations if e.has(g))
    rotor_speed = next(s for s in sp.solve(vertical, Omega) if s.is_positive)
    rest = [sp.expand(e.subs(Omega, rotor_speed)) for e in equations if not e.has(g)]
    solution = sp.solve(rest, [psi_dot, tau], dict=True)[0]  # linear in (psi_dot, tau)
    yaw_rate = sp.simplify(solution[psi_dot])
    torque = sp.simplify(solution[tau])
    roots = [s for s in sp.solve(sp.numer(sp.together(yaw_rate)), k) if s.is_positive]
    return TrirotorClosedForm(
        reaction=reaction,
        rotor_drag=rotor_drag,
        rotor_speed=rotor_speed,
        yaw_rate=yaw_rate,
        torque=torque,
        hover_condition=sp.simplify(roots[0]) if roots else None,
    )


def paper_equations() -> dict[str, sp.Expr]:
    """The paper's Eq. 29 (Omega*, psi_dot*) and Eq. 26 (k), in this module's symbols.

    The paper writes d_p1, d_r1, k_p1, l_1 for the (equal) rotor drag, body drag, thrust
    coefficient and arm; the k_r in its Omega* is read as k.
    """
    return {
        "Eq. 29 Omega*": sp.sqrt(g * m / (sp.sqrt(3) * k)),
        "Eq. 29 psi_dot*": -(3 ** sp.Rational(1, 4) * D_p * sp.sqrt(g * k * m) - 2 * g * k * l * m)
        / (2 * d_r * k),
        "Eq. 26 k": 4 * sp.sqrt(3) * D_p**2 / (l**2 * m * g),
    }


@dataclass(frozen=True)
class PaperComparison:
    """One of the paper's closed forms against the derivation in one convention."""

    equation: str
    reaction: Reaction
    rotor_drag: RotorDrag
    paper: sp.Expr
    derived: sp.Expr | None
    agrees: bool
    ratio: sp.Expr | None
    """derived / paper, simplified (1 when they agree)."""


def compare_with_paper(reaction: Reaction, rotor_drag: RotorDrag) -> list[PaperComparison]:
    """Compare Eq. 26 and Eq. 29 with the closed forms of one convention, symbolically."""
    cf = trirotor_closed_form(reaction, rotor_drag)
    paper = paper_equations()
    derived = {
        "Eq. 29 Omega*": cf.rotor_speed,
        "Eq. 29 psi_dot*": cf.yaw_rate,
        "Eq. 26 k": cf.hover_condition,
    }
    out = []
    for name, expr in paper.items():
        ours = derived[name]
        if ours is None:
            out.append(PaperComparison(name, reaction, rotor_drag, expr, None, False, None))
            continue
        agrees = sp.simplify(ours - expr) == 0
        ratio = sp.simplify(ours / expr)
        out.append(PaperComparison(name, reaction, rotor_drag, expr, ours, bool(agrees), ratio))
    return out
