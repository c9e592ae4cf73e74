"""Output structure and zero dynamics of the position output (paper Eq. 31-33, 42-43).

For the position output h = xi - xi_ref the relative degree is 3 per component (torque -> rotor
speed -> thrust -> acceleration, Sec. 2.1.3), so 9 of the 12 + n states are the integrator chains
sigma and n + 3 remain: the zero dynamics, 6-dimensional for the trirotor (attitude and its rates;
yaw enters only through its rate). They are computed on the yaw-free model, where the spinning
hover is an equilibrium: with u* = -alpha^-1 beta the closed loop leaves the zero-output manifold
Z* = {sigma = 0} invariant, and its Jacobian restricted to the tangent space of Z* (the kernel of
d sigma) is the linearized zero dynamics. psi adds one structural zero eigenvalue.

At an equilibrium that Jacobian is linear algebra on the yaw-free linearization (A, B), which
the controllability analysis computes anyway (:func:`linear_zero_dynamics`): no Lie derivative
is traced or compiled for it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from trirotor.analysis.controllability import Linearization, yaw_free_linearization
from trirotor.analysis.equilibria import Equilibrium, euler_model_at
from trirotor.model.airframe import Airframe
from trirotor.model.dynamics import EulerModel, QuaternionModel
from trirotor.model.lie import Decoupling, decoupling, relative_degree
from trirotor.model.reduced import YawReducedModel

__all__ = [
    "MAP_PARAMETERS",
    "LinearZeroDynamics",
    "ZeroDynamics",
    "ZeroDynamicsMap",
    "alpha_singular_rotors",
    "linear_decoupling",
    "linear_relative_degree",
    "linear_zero_dynamics",
    "position_decoupling",
    "position_relative_degree",
    "position_rows",
    "zero_dynamics",
    "zero_dynamics_map",
]


def _position(t: jax.Array, x: jax.Array) -> jax.Array:
    del t
    return x[0:3]  # e = Rz(psi)^T (xi - xi_ref) in the yaw-free model; xi - xi_ref in Euler form


def position_relative_degree(model: EulerModel | YawReducedModel, x: jax.Array) -> tuple[int, ...]:
    """Relative degree of the position output at x (Euler or yaw-free model; the same for both,
    as e = Rz(psi)^T (xi - xi_ref) and its first derivatives do not see the inputs)."""
    return relative_degree(_position, model.f, model.g, 0.0, x)


def position_decoupling(
    model: EulerModel | YawReducedModel, x: jax.Array, degrees: tuple[int, ...] | None = None
) -> Decoupling:
    """Relative degree (unless given) and decoupling of the position output at x."""
    degrees = position_relative_degree(model, x) if degrees is None else degrees
    return decoupling(_position, model.f, model.g, degrees)


def alpha_singular_rotors(
    airframe: Airframe, x_euler: np.ndarray, *, rtol: float = 1e-12
) -> list[int]:
    """Rotors (1-based) whose speed is zero at x: exactly where alpha of the position output is
    singular, since alpha = R A diag(2 k_i |Omega_i|) J_Omega / m with J_Omega invertible."""
    Omega = np.asarray(x_euler)[12:]
    scale = max(float(np.max(np.abs(Omega))), 1.0)
    return [i + 1 for i, w in enumerate(Omega) if abs(w) <= rtol * scale]


@dataclass(frozen=True)
class ZeroDynamics:
    """Linearized zero dynamics of the position output at a (relative) equilibrium."""

    relative_degree: tuple[int, ...]
    dimension: int
    """n_states - sum(r) of the full Euler model (6 for the trirotor)."""
    eigenvalues: np.ndarray
    """The dimension - 1 eigenvalues on the yaw-free model, plus the structural 0 of psi."""
    alpha: np.ndarray
    """The decoupling matrix at the point (yaw-free model; the Euler model's at psi = 0)."""
    alpha_singular_values: np.ndarray
    invariance_defect: float
    """How exactly T Z* is invariant (:class:`LinearZeroDynamics`; a self-check, ~1e-12)."""

    @property
    def max_real_part(self) -> float:
        """Largest real part, the structural psi eigenvalue excluded."""
        return float(np.max(self.eigenvalues[:-1].real))

    @property
    def stable(self) -> bool:
        """All eigenvalues but psi's have negative real part."""
        return self.max_real_part < 0


def linear_relative_degree(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, *, max_order: int = 6, tol: float = 1e-10
) -> tuple[int, ...]:
    """Relative degree of each output of the linear system (A, B, C): r_i is the first k with
    C_i A^(k-1) B != 0, a row counting as zero below ``tol`` times the norm of
    |C_i A^(k-1)| |B| (elementwise absolute values; the criterion of
    :func:`trirotor.model.lie.relative_degree`, invariant under scalings of states and time).

    At an equilibrium x0 of x_dot = F(x, u) with A, B its Jacobians and C = dh/dx,
    C A^k = d(L_F^k h)/dx (x0), so C_i A^(r_i-1) B is the row of alpha(x0) and the degree is the
    nonlinear one wherever that is defined (alpha(x0) of full rank).

    Raises:
        ValueError: if some output does not see the input within ``max_order`` derivatives.
    """
    degrees: list[int | None] = [None] * C.shape[0]
    rows = np.array(C, dtype=float)
    for k in range(max_order):
        for i, row in enumerate(rows):
            seen = np.linalg.norm(row @ B) > tol * np.linalg.norm(np.abs(row) @ np.abs(B))
            if degrees[i] is None and seen:
                degrees[i] = k + 1
        if all(d is not None for d in degrees):
            return tuple(int(d) for d in degrees)
        rows = rows @ A
    missing = [i for i, d in enumerate(degrees) if d is None]
    raise ValueError(f"outputs {missing}: no input appears within {max_order} derivatives")


def linear_decoupling(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, degrees: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(d sigma, L, alpha) of the linear system: the chains' rows C_i A^k (k < r_i, ordered as
    sigma of Eq. 32) and y^(r) = L x + alpha u with L_i = C_i A^(r_i), alpha_i = C_i A^(r_i-1) B
    (Eq. 35 linearized)."""
    dsigma, L, alpha = [], [], []
    for c, r in zip(C, degrees, strict=True):
        powers = [c]
        for _ in range(r):
            powers.append(powers[-1] @ A)
        dsigma += powers[:r]
        L.append(powers[r])
        alpha.append(powers[r - 1] @ B)
    return np.array(dsigma), np.array(L), np.array(alpha)


class LinearZeroDynamics(NamedTuple):
    """The zero dynamics of a linearization: x = N z on T Z*, z_dot = A_zd z."""

    A_zd: np.ndarray
    alpha: np.ndarray
    N: np.ndarray
    """Basis of T Z* = ker d sigma (orthonormal in the scaled states x / s)."""
    invariance_defect: float
    """|A N - B F - N A_zd| / |A| in the scaled states: how exactly T Z* is invariant under
    the output-zeroing feedback (a self-check, ~1e-12)."""


def linear_zero_dynamics(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, x: np.ndarray, degrees: tuple[int, ...]
) -> LinearZeroDynamics:
    """Zero dynamics of the linearization (A, B, C) at an equilibrium x.

    The linear approximation of the zero dynamics at an equilibrium is the zero dynamics of the
    linear approximation (Isidori, Nonlinear Control Systems, 3rd ed., Sec. 4.3). T Z* is the
    kernel of d sigma (Eq. 32); the feedback u = -alpha^-1 beta keeps it invariant, so
    A N - B F = N A_zd for some F, and [N, B] [A_zd; F] = A N is solved by least squares:
    that never forms C A^r, whose terms (psi_dot^3 ~ 1e14 at a fast spin) cancel, and agrees
    with the zeros of the Rosenbrock pencil to 1e-8 down to a body drag of 1e-6
    (``tests/integration/test_zero_dynamics_scales.py``), where A - B alpha^-1 C A^r lost 3 %.

    Everything runs in the scaled states x / s (:func:`state_scales`) with the rows of d sigma
    normalised, and N is orthonormal there: unscaled, the slow zero-dynamics eigenvalues
    (0.01 1/s) drown in the round-off of the spin terms.
    """
    s = state_scales(np.asarray(x, dtype=float), np)
    A_s, B_s, C_s = A * s[None, :] / s[:, None], B / s[:, None], C * s[None, :]
    dsigma, _, alpha = linear_decoupling(A_s, B_s, C_s, degrees)
    dsigma = dsigma / np.linalg.norm(dsigma, axis=1, keepdims=True)  # same null space
    _, _, Vt = np.linalg.svd(dsigma)
    N_s = Vt[sum(degrees) :].T  # orthonormal basis of T Z* in the scaled states
    basis = np.hstack([N_s, B_s])
    solution = np.linalg.lstsq(basis, A_s @ N_s, rcond=None)[0]
    defect = np.linalg.norm(basis @ solution - A_s @ N_s) / np.linalg.norm(A_s)
    A_zd = solution[: N_s.shape[1]]
    return LinearZeroDynamics(A_zd, alpha, N_s * s[:, None], float(defect))


def state_scales(x: jax.Array, xp: Any = jnp) -> jax.Array:
    """Characteristic magnitudes of the states at the operating point: max(|x_i|, 1)
    (``xp``: the array namespace, ``jax.numpy`` or ``numpy``)."""
    return xp.maximum(xp.abs(x), 1.0)


def position_rows(n_states: int) -> np.ndarray:
    """C = d e / dx of the yaw-free model's position output (its first three states)."""
    return np.eye(3, n_states)


def zero_dynamics(
    model: EulerModel | QuaternionModel,
    eq: Equilibrium,
    *,
    degrees: tuple[int, ...] | None = None,
    linearization: Linearization | None = None,
) -> ZeroDynamics:
    """Zero dynamics of ``model``'s position output at a spinning (or true) equilibrium, from
    the yaw-free linearization there (:func:`linear_zero_dynamics`); ``degrees``: its relative
    degree there (:func:`linear_relative_degree`) and ``linearization``: the
    :func:`yaw_free_linearization` at ``eq``, if already known."""
    lin = yaw_free_linearization(model, eq) if linearization is None else linearization
    C = position_rows(lin.A.shape[0])
    degrees = linear_relative_degree(lin.A, lin.B, C) if degrees is None else degrees
    linear = linear_zero_dynamics(lin.A, lin.B, C, lin.x0, degrees)
    eigenvalues = np.linalg.eigvals(linear.A_zd)
    order = np.argsort(-eigenvalues.real)
    return ZeroDynamics(
        relative_degree=degrees,
        dimension=euler_model_at(model, eq).n_states - sum(degrees),
        eigenvalues=np.concatenate([eigenvalues[order], [0.0]]),
        alpha=linear.alpha,
        alpha_singular_values=np.linalg.svd(linear.alpha, compute_uv=False),
        invariance_defect=linear.invariance_defect,
    )


MAP_PARAMETERS = {
    "d_r": "body drag D_r = d_r I (N m s)",
    "j": "body inertia J_r = j I (kg m^2)",
    "D_p": "rotor drag (N m s)",
    "J_p": "rotor spin inertia (kg m^2)",
    "k": "thrust coefficient (N s^2)",
    "m": "mass (kg)",
}


def _with_parameter(af: Airframe, name: str, value: jax.Array) -> Airframe:
    if name == "d_r":
        return eqx.tree_at(lambda a: a.body_drag, af, value * jnp.eye(3))
    if name == "j":
        return eqx.tree_at(lambda a: a.inertia, af, value * jnp.eye(3))
    if name == "m":
        return eqx.tree_at(lambda a: a.mass, af, value)
    field = {"D_p": "drag", "J_p": "spin_inertia", "k": "thrust_coefficient"}[name]
    return eqx.tree_at(lambda a: [getattr(r, field) for r in a.rotors], af, [value] * af.n_rotors)


@dataclass(frozen=True)
class ZeroDynamicsMap:
    """Largest real part of the zero-dynamics eigenvalues on a parameter grid."""

    x_name: str
    x_values: np.ndarray
    y_name: str
    y_values: np.ndarray
    max_real_part: np.ndarray
    """Shape (len(y_values), len(x_values))."""
    yaw_rate: np.ndarray
    reaction: str
    rotor_drag: str


def zero_dynamics_map(
    model: EulerModel | QuaternionModel,
    x: tuple[str, np.ndarray],
    y: tuple[str, np.ndarray],
) -> ZeroDynamicsMap:
    """Max real part of the position-output zero dynamics over two parameters of ``model``, a
    symmetric trirotor (names in ``MAP_PARAMETERS``), vectorized with jax.vmap in one compiled
    call; ``model``'s airframe and conventions are used.

    The spinning hover at each grid point comes from the sympy closed forms
    (:mod:`trirotor.analysis.closed_forms`), which is what makes the sweep vectorizable.
    """
    import sympy as sp  # here only: analyze imports it beside its JAX work (report.py)

    from trirotor.analysis import closed_forms as cf

    for name, _ in (x, y):
        if name not in MAP_PARAMETERS:
            raise ValueError(f"parameter {name!r}: valid names are {sorted(MAP_PARAMETERS)}")
    airframe, reaction, rotor_drag = model.airframe, model.reaction, model.rotor_drag
    cf.symmetric_parameters(airframe)  # raises for a non-symmetric airframe
    form = cf.trirotor_closed_form(reaction, rotor_drag)
    symbols = (cf.m, cf.g, cf.l, cf.k, cf.j, cf.d_r, cf.J_p, cf.D_p)
    Omega_fn = sp.lambdify(symbols, form.rotor_speed, "jax")
    rate_fn = sp.lambdify(symbols, form.yaw_rate, "jax")
    base = cf.symmetric_parameters(airframe)
    phi, theta = np.pi / 4, -np.arctan(1 / np.sqrt(2.0))
    reduced0 = YawReducedModel(model.euler())

    def point(xv: jax.Array, yv: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
        af = _with_parameter(_with_parameter(airframe, x[0], xv), y[0], yv)
        values = dict(base)
        values[getattr(cf, x[0])] = xv
        values[getattr(cf, y[0])] = yv
        args = [values[s] for s in symbols]
        Omega, rate = Omega_fn(*args), rate_fn(*args)
        state = jnp.concatenate(
            [
                jnp.zeros(6),
                jnp.array([phi, theta, 0.0, 0.0]),
                jnp.atleast_1d(rate),
                jnp.full(3, Omega),
            ]
        )
        reduced = eqx.tree_at(lambda r: r.model.airframe, reduced0, af)
        f, g = reduced.affine(state)
        torques = jnp.linalg.solve(g[-3:], -f[-3:])  # Omega_dot = 0
        A, B = jax.jacfwd(reduced.F, argnums=(0, 1))(state, torques)
        return A, B, state, rate

    xs, ys = np.asarray(x[1], dtype=float), np.asarray(y[1], dtype=float)
    X, Y = np.meshgrid(xs, ys)
    A, B, states, rates = (
        np.asarray(a) for a in eqx.filter_jit(jax.vmap(point))(X.ravel(), Y.ravel())
    )
    C = position_rows(A.shape[1])
    max_re = [
        np.max(np.linalg.eigvals(linear_zero_dynamics(a, b, C, z, (3, 3, 3)).A_zd).real)
        for a, b, z in zip(A, B, states, strict=True)
    ]
    return ZeroDynamicsMap(
        x_name=x[0],
        x_values=xs,
        y_name=y[0],
        y_values=ys,
        max_real_part=np.asarray(max_re).reshape(X.shape),
        yaw_rate=np.asarray(rates).reshape(X.shape),
        reaction=reaction,
        rotor_drag=rotor_drag,
    )
