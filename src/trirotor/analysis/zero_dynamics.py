"""Output structure and zero dynamics of the position output (paper Eq. 31-33, 42-43).

For the position output h = xi - xi_ref the relative degree is 3 per component (torque -> rotor
speed -> thrust -> acceleration, Sec. 2.1.3), so 9 of the 12 + n states are the integrator chains
sigma and n + 3 remain: the zero dynamics, 6-dimensional for the trirotor (attitude and its rates;
yaw enters only through its rate). They are computed on the yaw-free model, where the spinning
hover is an equilibrium: with u* = -alpha^-1 beta the closed loop leaves the zero-output manifold
Z* = {sigma = 0} invariant, and its Jacobian restricted to the tangent space of Z* (the kernel of
d sigma) is the linearized zero dynamics. psi adds one structural zero eigenvalue.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from trirotor.analysis.equilibria import Equilibrium, euler_model_at
from trirotor.model.airframe import Airframe, unnamed
from trirotor.model.dynamics import EulerModel, QuaternionModel
from trirotor.model.lie import (
    Decoupling,
    decoupling,
    decoupling_terms,
    lie_derivative,
    lie_derivatives,
    relative_degree,
)
from trirotor.model.reduced import YawReducedModel

__all__ = [
    "MAP_PARAMETERS",
    "ZeroDynamics",
    "ZeroDynamicsMap",
    "alpha_singular_rotors",
    "position_decoupling",
    "position_relative_degree",
    "zero_dynamics",
    "zero_dynamics_jacobian",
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
    """|A_cl N - N A_zd| / |A_cl|: how exactly T Z* is invariant (a self-check, ~1e-12)."""

    @property
    def max_real_part(self) -> float:
        """Largest real part, the structural psi eigenvalue excluded."""
        return float(np.max(self.eigenvalues[:-1].real))

    @property
    def stable(self) -> bool:
        """All eigenvalues but psi's have negative real part."""
        return self.max_real_part < 0


def zero_dynamics_jacobian(
    reduced: YawReducedModel, x: jax.Array, degrees: tuple[int, ...]
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """(A_zd, alpha, A_cl, N) at x, N a basis of T Z*; JAX-traceable (vmaps).

    The projection runs in the scaled states x / s (:func:`state_scales`) with the rows of
    d sigma / dx normalised, and N is orthonormal there: at a fast spin (|psi_dot| ~ 1e4 rad/s,
    |A_cl| ~ 1e14) the unscaled projection lost the slow zero-dynamics eigenvalues (0.01 1/s)
    to round-off, and called an unstable hover stable.

    A_cl, the Jacobian of z -> F(z, u*(z)) with u* = -alpha^-1 beta, by the implicit function
    theorem: phi(z, u) = L_F(., u) L_f^(r-1) h (z) = beta(z) + alpha(z) u vanishes along u*(z),
    so du*/dz = -alpha^-1 dphi/dz at u = u*, and A_cl = F_z - F_u alpha^-1 dphi/dz. Exact, as
    differentiating u* is, but without differentiating alpha (itself a Jacobian of L_f^(r-1) h):
    for the trirotor a 22 % smaller graph and about 1 s less XLA compile per model.
    """
    hs = lie_derivatives(_position, reduced.f, max(degrees) - 1)
    _, alpha, beta = decoupling_terms(_position, reduced.f, reduced.g, degrees, 0.0, x)
    u = jnp.linalg.solve(alpha, -beta)

    def chains(z: jax.Array) -> jax.Array:  # sigma (Eq. 32), as decoupling_terms orders it
        return jnp.concatenate(
            [jnp.stack([hs[k](0.0, z)[i] for k in range(r)]) for i, r in enumerate(degrees)]
        )

    def phi(z: jax.Array) -> jax.Array:  # y^(r) = beta + alpha u at the fixed u (Eq. 35)
        along = {r: lie_derivative(hs[r - 1], lambda w: reduced.F(w, u)) for r in set(degrees)}
        rows = {r: L(0.0, z) for r, L in along.items()}
        return jnp.stack([rows[r][i] for i, r in enumerate(degrees)])

    F_z = jax.jacfwd(lambda z: reduced.F(z, u))(x)
    F_u = jax.jacfwd(lambda v: reduced.F(x, v))(u)
    A_cl = F_z - F_u @ jnp.linalg.solve(alpha, jax.jacfwd(phi)(x))
    s = state_scales(x)
    dsigma = jax.jacfwd(chains)(x) * s[None, :]
    dsigma = dsigma / jnp.linalg.norm(dsigma, axis=1, keepdims=True)  # same null space
    r = sum(degrees)
    _, _, Vt = jnp.linalg.svd(dsigma)
    N_s = Vt[r:].T  # orthonormal basis of T Z* in the scaled states
    A_s = A_cl * s[None, :] / s[:, None]
    return N_s.T @ A_s @ N_s, alpha, A_cl, N_s * s[:, None]


def state_scales(x: jax.Array, xp: Any = jnp) -> jax.Array:
    """Characteristic magnitudes of the states at the operating point: max(|x_i|, 1)
    (``xp``: the array namespace, ``jax.numpy`` or ``numpy``)."""
    return xp.maximum(xp.abs(x), 1.0)


def zero_dynamics(
    model: EulerModel | QuaternionModel,
    eq: Equilibrium,
    *,
    degrees: tuple[int, ...] | None = None,
) -> ZeroDynamics:
    """Zero dynamics of ``model``'s position output at a spinning (or true) equilibrium;
    ``degrees``: its relative degree there (:func:`position_relative_degree`) if already known."""
    euler = euler_model_at(model, eq)
    reduced = YawReducedModel(euler)
    x = jnp.asarray(eq.reduced_state)
    degrees = position_relative_degree(reduced, x) if degrees is None else degrees
    jacobians = eqx.filter_jit(zero_dynamics_jacobian)(unnamed(reduced), x, degrees)
    A_zd, alpha, A_cl, N = (np.asarray(a) for a in jacobians)
    s = state_scales(eq.reduced_state, np)  # the defect in the scaled states: N orthonormal
    A_s, N_s = A_cl * s[None, :] / s[:, None], N / s[:, None]
    defect = float(np.linalg.norm(A_s @ N_s - N_s @ A_zd) / np.linalg.norm(A_s))
    eigenvalues = np.concatenate([np.asarray(jnp.linalg.eigvals(A_zd)), [0.0]])
    order = np.argsort(-eigenvalues[:-1].real)
    return ZeroDynamics(
        relative_degree=degrees,
        dimension=euler.n_states - sum(degrees),
        eigenvalues=np.concatenate([eigenvalues[:-1][order], [0.0]]),
        alpha=alpha,
        alpha_singular_values=np.linalg.svd(alpha, compute_uv=False),
        invariance_defect=defect,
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

    def point(xv: jax.Array, yv: jax.Array) -> tuple[jax.Array, jax.Array]:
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
        A_zd = zero_dynamics_jacobian(reduced, state, (3, 3, 3))[0]
        return jnp.max(jnp.linalg.eigvals(A_zd).real), rate

    xs, ys = np.asarray(x[1], dtype=float), np.asarray(y[1], dtype=float)
    X, Y = np.meshgrid(xs, ys)
    grid = eqx.filter_jit(jax.vmap(point))
    max_re, rates = grid(jnp.asarray(X.ravel()), jnp.asarray(Y.ravel()))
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
