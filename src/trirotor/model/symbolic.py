"""Symbolic twin: the Euler-angle model derived with sympy by Lagrange's method (paper Eq. 10-14).

This derivation shares nothing with :mod:`trirotor.model.dynamics` but the paper's definitions: the
rotation matrix and T are built here from elementary rotations (Eq. 6, 8), the equations of motion
come from the kinetic energy K (Eq. 10), potential U (Eq. 11), dissipation D (Eq. 13) and the
generalized forces (Eq. 14), with the rotors' angles relative to the body as coordinates. The
numeric Newton-Euler model is tested against it.

Coordinates q = (x, y, z, phi, theta, psi, beta_1..beta_n), velocities
q_dot = (x_dot, ..., psi_dot, Omega_1..Omega_n). Lagrange's equations

    d/dt dL/dq_dot - dL/dq + dD/dq_dot = Q
    <=>  M(q) q_ddot = Q + dL/dq - (d^2 L / dq_dot dq) q_dot - dD/dq_dot,   M = d^2 L / dq_dot^2

are kept in this mass-matrix form (M is inverted numerically when evaluated), which keeps the
expressions small enough to print.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from trirotor.model.airframe import Airframe
from trirotor.model.conventions import Conventions, Reaction, RotorDrag

__all__ = ["LagrangianModel", "derive_euler_model", "has_trirotor_layout", "trirotor_layout"]


def _rotation(axis: int, angle: sp.Expr) -> sp.Matrix:
    """Elementary rotation (body to inertial components) about coordinate axis 0, 1 or 2."""
    c, s = sp.cos(angle), sp.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    Rm = sp.eye(3)
    Rm[i, i], Rm[i, j], Rm[j, i], Rm[j, j] = c, -s, s, c
    return Rm


def _symmetric_matrix(name: str) -> tuple[sp.Matrix, list[sp.Symbol]]:
    xx, yy, zz, xy, xz, yz = sp.symbols(
        f"{name}_xx {name}_yy {name}_zz {name}_xy {name}_xz {name}_yz", real=True
    )
    return sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]), [xx, yy, zz, xy, xz, yz]


@dataclass(frozen=True)
class LagrangianModel:
    """The derived Euler-angle model of a rotorcraft, with symbolic parameters.

    ``mass_matrix @ q_ddot = forcing`` are the equations of motion (paper Eq. 14); the state is
    the paper's 12 + n vector ``[xi, xi_dot, eta, eta_dot, Omega]`` (Eq. 5).
    """

    coordinates: tuple[sp.Symbol, ...]
    velocities: tuple[sp.Symbol, ...]
    inputs: tuple[sp.Symbol, ...]
    parameters: tuple[sp.Symbol, ...]
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr
    dissipation: sp.Expr
    generalized_forces: sp.Matrix
    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    reaction: Reaction
    rotor_drag: RotorDrag
    layout_symbols: tuple[sp.Symbol, ...]

    @property
    def n_rotors(self) -> int:
        return len(self.inputs)

    @property
    def state(self) -> tuple[sp.Symbol, ...]:
        """The 12 + n state symbols in the order of :class:`trirotor.EulerModel`."""
        q, v = self.coordinates, self.velocities
        return (*q[:3], *v[:3], *q[3:6], *v[3:6], *v[6:])

    def latex(self) -> str:
        """K, U, D and the 6 + n Lagrange equations (Eq. 14) as a LaTeX ``align*`` block."""
        n_body = 6
        accelerations = [
            sp.Symbol(rf"\ddot{{{sp.latex(c)}}}") for c in self.coordinates[:n_body]
        ] + [sp.Symbol(rf"\dot{{\Omega}}_{{{i + 1}}}") for i in range(self.n_rotors)]
        lhs = self.mass_matrix * sp.Matrix(accelerations)
        lines = [
            rf"K &= {sp.latex(self.kinetic_energy)}",
            rf"U &= {sp.latex(self.potential_energy)}",
            rf"D &= {sp.latex(self.dissipation)}",
        ]
        for j, c in enumerate(self.coordinates):
            lines.append(rf"{sp.latex(lhs[j])} &= {sp.latex(self.forcing[j])} && ({sp.latex(c)})")
        return "\\begin{align*}\n" + " \\\\\n".join(lines) + "\n\\end{align*}"

    def parameter_values(self, airframe: Airframe) -> dict[sp.Symbol, float]:
        """Values of :attr:`parameters` (and of the layout's arm length, if any) for an airframe."""
        if airframe.n_rotors != self.n_rotors:
            raise ValueError(
                f"airframe: the model has {self.n_rotors} rotors, the airframe {airframe.n_rotors}"
            )
        J, Dr = np.asarray(airframe.inertia), np.asarray(airframe.body_drag)
        sym = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
        values = [float(airframe.mass), float(airframe.gravity)]
        values += [float(J[i]) for i in sym] + [float(Dr[i]) for i in sym]
        for name in ("thrust_coefficients", "spin_inertias", "rotor_drags"):
            values += [float(v) for v in np.asarray(getattr(airframe, name))]
        out = dict(zip(self.parameters, values, strict=True))
        if self.layout_symbols:  # the symbolic trirotor layout: arm length l
            if not has_trirotor_layout(airframe):
                raise ValueError("airframe: rotor layout is not the paper's trirotor layout")
            out[self.layout_symbols[0]] = float(airframe.rotors[0].position[0])
        return out

    @functools.cached_property
    def _lambdified(self) -> tuple[Callable, Callable]:
        args = (
            self.coordinates,
            self.velocities,
            self.inputs,
            (*self.parameters, *self.layout_symbols),
        )
        return sp.lambdify(args, self.mass_matrix, "numpy"), sp.lambdify(
            args, self.forcing, "numpy"
        )

    def numeric(
        self, values: Mapping[sp.Symbol, float]
    ) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """A numpy function (x, u) -> x_dot of the 12 + n state for fixed parameter values."""
        M_fun, F_fun = self._lambdified
        p = [values[s] for s in (*self.parameters, *self.layout_symbols)]
        n = self.n_rotors

        def vector_field(x: np.ndarray, u: np.ndarray) -> np.ndarray:
            x = np.asarray(x, dtype=float)
            q = np.concatenate([x[0:3], x[6:9], np.zeros(n)])
            v = np.concatenate([x[3:6], x[9:12], x[12:]])
            M = np.asarray(M_fun(q, v, u, p), dtype=float)
            rhs = np.asarray(F_fun(q, v, u, p), dtype=float).reshape(-1)
            a = np.linalg.solve(M, rhs)
            return np.concatenate([v[0:3], a[0:3], v[3:6], a[3:6], a[6:]])

        return vector_field


def has_trirotor_layout(airframe: Airframe) -> bool:
    """True if the airframe has the paper's layout (Eq. 2) with right-handed rotors, any arm l."""
    if airframe.n_rotors != 3 or any(int(r.handedness) != 1 for r in airframe.rotors):
        return False
    l = float(airframe.rotors[0].position[0])
    positions, axes = trirotor_layout(l)
    return bool(
        np.allclose(np.asarray(airframe.positions), positions, rtol=0.0, atol=1e-12)
        and np.allclose(np.asarray(airframe.axes), axes, rtol=0.0, atol=1e-12)
    )


def trirotor_layout(l: sp.Expr) -> tuple[list[list[sp.Expr]], list[list[int]]]:
    """Paper Eq. 2: rotor 1 along y at l e_x, rotor 2 along z at l e_y, rotor 3 along x at l e_z."""
    return [[l, 0, 0], [0, l, 0], [0, 0, l]], [[0, 1, 0], [0, 0, 1], [1, 0, 0]]


def derive_euler_model(
    layout: Airframe | None = None,
    *,
    reaction: Reaction = "physical",
    rotor_drag: RotorDrag = "absolute",
) -> LagrangianModel:
    """Derive the Euler-angle equations of motion by Lagrange's method.

    Args:
        layout: take the rotor positions, axes and handedness (numbers) from this airframe; by
            default the paper's trirotor with symbolic arm length l and right-handed rotors.
        reaction: ``"physical"`` (motor torques are internal: generalized force tau on the rotor
            angles only) or ``"paper"`` (Eq. 2: also -tau on the body moment N_r).
        rotor_drag: ``"absolute"`` (Eq. 13, D_p on Omega + a . omega) or ``"relative"`` (Eq. 1).
    """
    Conventions(reaction, rotor_drag)  # raises, naming the field and the valid values
    if layout is None:
        return _derive(None, reaction, rotor_drag)
    numbers = tuple(
        (tuple(map(float, r.position)), tuple(map(float, r.axis)), int(r.handedness))
        for r in layout.rotors
    )
    return _derive(numbers, reaction, rotor_drag)


@functools.cache
def _derive(
    layout: tuple[tuple[tuple[float, ...], tuple[float, ...], int], ...] | None,
    reaction: Reaction,
    rotor_drag: RotorDrag,
) -> LagrangianModel:
    if layout is None:
        l = sp.Symbol("l", positive=True)
        positions, axes = trirotor_layout(l)
        handedness: Sequence[int] = (1, 1, 1)
        layout_symbols: tuple[sp.Symbol, ...] = (l,)
    else:
        positions = [[sp.Float(c) for c in p] for p, _, _ in layout]
        axes = [[sp.Float(c) for c in a] for _, a, _ in layout]
        handedness = [h for _, _, h in layout]
        layout_symbols = ()
    n = len(positions)

    x, y, z, phi, theta, psi = sp.symbols("x y z phi theta psi", real=True)
    xd, yd, zd, phid, thetad, psid = sp.symbols(
        r"\dot{x} \dot{y} \dot{z} \dot{\phi} \dot{\theta} \dot{\psi}", real=True
    )
    beta = sp.symbols(f"beta_1:{n + 1}", real=True)
    Omega = sp.symbols(f"Omega_1:{n + 1}", real=True)
    tau = sp.symbols(f"tau_1:{n + 1}", real=True)
    m, g = sp.symbols("m g", positive=True)
    J, J_syms = _symmetric_matrix("J_r")
    Dr, Dr_syms = _symmetric_matrix("D_r")
    k = sp.symbols(f"k_1:{n + 1}", nonnegative=True)
    Jp = sp.symbols(f"J_p1:{n + 1}", positive=True)
    Dp = sp.symbols(f"D_p1:{n + 1}", nonnegative=True)

    # Eq. 6: R = Rz(psi) Ry(theta) Rx(phi)
    # Eq. 8: omega_r = Rx^T Ry^T psi_dot e_z + Rx^T theta_dot e_y + phi_dot e_x
    Rx, Ry, Rz = _rotation(0, phi), _rotation(1, theta), _rotation(2, psi)
    R = Rz * Ry * Rx
    omega = (
        Rx.T * Ry.T * sp.Matrix([0, 0, psid])
        + Rx.T * sp.Matrix([0, thetad, 0])
        + sp.Matrix([phid, 0, 0])
    )
    omega = omega.applyfunc(sp.expand)
    xi_dot = sp.Matrix([xd, yd, zd])
    a = [sp.Matrix(ai) for ai in axes]
    r = [sp.Matrix(ri) for ri in positions]
    s = [Omega[i] + (a[i].T * omega)[0] for i in range(n)]  # absolute spin rates

    K = (xi_dot.T * xi_dot)[0] * m / 2 + (omega.T * J * omega)[0] / 2
    K += sum(Jp[i] * s[i] ** 2 for i in range(n)) / 2  # Eq. 10
    U = m * g * z  # Eq. 11
    rotor_rate = s if rotor_drag == "absolute" else list(Omega)
    D = (omega.T * Dr * omega)[0] / 2 + sum(Dp[i] * rotor_rate[i] ** 2 for i in range(n)) / 2

    thrust = [handedness[i] * k[i] * Omega[i] * sp.Abs(Omega[i]) for i in range(n)]  # Eq. 4
    force = sum((thrust[i] * a[i] for i in range(n)), sp.zeros(3, 1))
    N_r = sum((r[i].cross(thrust[i] * a[i]) for i in range(n)), sp.zeros(3, 1))
    if reaction == "paper":
        N_r -= sum((tau[i] * a[i] for i in range(n)), sp.zeros(3, 1))  # Eq. 2
    # Eq. 9: N_eta = T^T N_r with omega_r = T eta_dot, T = d omega_r / d eta_dot
    T = omega.jacobian([phid, thetad, psid])
    Q = sp.Matrix.vstack(R * force, T.T * N_r, sp.Matrix(tau))  # Eq. 14

    q = (x, y, z, phi, theta, psi, *beta)
    v = (xd, yd, zd, phid, thetad, psid, *Omega)
    L = K - U
    dL_dv = sp.Matrix([sp.diff(L, vi) for vi in v])
    M = dL_dv.jacobian(v)
    forcing = (
        Q
        + sp.Matrix([sp.diff(L, qi) for qi in q])
        - dL_dv.jacobian(q) * sp.Matrix(v)
        - sp.Matrix([sp.diff(D, vi) for vi in v])
    )
    parameters = (m, g, *J_syms, *Dr_syms, *k, *Jp, *Dp)
    return LagrangianModel(
        coordinates=q,
        velocities=v,
        inputs=tau,
        parameters=parameters,
        kinetic_energy=K,
        potential_energy=U,
        dissipation=D,
        generalized_forces=Q,
        mass_matrix=M.applyfunc(sp.simplify),
        forcing=forcing.applyfunc(sp.expand),
        reaction=reaction,
        rotor_drag=rotor_drag,
        layout_symbols=layout_symbols,
    )
