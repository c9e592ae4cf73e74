"""Equilibria and spinning relative equilibria of any airframe (paper Sec. 3.1, Eq. 23-29).

A *relative equilibrium* (the paper's spinning hover, Eq. 29) holds the position, spins the body
at a constant rate psi_dot* about the inertial vertical with the tilt fixed, and keeps the rotor
speeds constant; psi is arbitrary. A *true equilibrium* is the same with psi_dot* = 0.

Unknowns: the tilt (phi, theta) with psi = 0, the yaw rate (relative equilibria only) and the
rotor speeds; the motor torques follow from Omega_dot = 0 (the rotor rows of g are invertible).
The equations are xi_ddot = 0 and omega_dot = 0, scaled to be dimensionless (xi_ddot / g and
J_r omega_dot / (m g L), L the largest arm). They are solved by Levenberg-Marquardt from several
seeds; whether a solution exists is decided by the residual, which is always reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

from trirotor.analysis.search import search_equations
from trirotor.model.airframe import Airframe, unnamed
from trirotor.model.conventions import Conventions, Reaction, RotorDrag
from trirotor.model.dynamics import (
    EulerModel,
    QuaternionModel,
    euler_state_from_quaternion_state,
    traced_affine,
)
from trirotor.model.rotation import quaternion_from_euler

__all__ = [
    "Equilibrium",
    "euler_model_at",
    "find_equilibrium",
    "find_relative_equilibrium",
    "vertical_in_body",
]

Array = jax.Array

RESIDUAL_TOL = 1e-9
"""Scaled residual below which a solution counts as an (relative) equilibrium."""


def vertical_in_body(phi: Array | float, theta: Array | float, xp: Any = jnp) -> jax.Array:
    """Body components of the inertial vertical, R^T e_z = (-s_th, c_th s_phi, c_phi c_th)
    (``xp``: the array namespace, ``jax.numpy`` or ``numpy``)."""
    return xp.array([-xp.sin(theta), xp.cos(theta) * xp.sin(phi), xp.cos(phi) * xp.cos(theta)])


@dataclass(frozen=True)
class Equilibrium:
    """Result of :func:`find_equilibrium` / :func:`find_relative_equilibrium`.

    ``exists`` is decided by ``residual < tolerance``; when it is False the other fields describe
    the best (smallest-residual) point found, and ``message`` says so: "no ... exists" only when
    ``proven`` (a reason that holds for every point, :func:`no_equilibrium_reason`), otherwise
    "the ... search did not converge" (none found; that is not a proof that none exists).
    """

    kind: Literal["equilibrium", "relative equilibrium"]
    exists: bool
    residual: float
    tolerance: float
    attitude: np.ndarray
    """(phi, theta) in rad; psi is arbitrary and set to 0."""
    yaw_rate: float
    """psi_dot* (rad/s), 0 for a true equilibrium."""
    rotor_speeds: np.ndarray
    """Omega* (rad/s), relative to the body."""
    torques: np.ndarray
    """tau* (N m)."""
    quaternion_state: np.ndarray
    euler_state: np.ndarray
    reaction: Reaction
    rotor_drag: RotorDrag
    seeds_tried: int
    message: str
    proven: bool = True
    """False when no point was found but nothing proves that none exists."""

    @property
    def conventions(self) -> Conventions:
        """The conventions of the model it was found for."""
        return Conventions(self.reaction, self.rotor_drag)

    @property
    def reduced_state(self) -> np.ndarray:
        """State of the yaw-free model (:class:`trirotor.model.reduced.YawReducedModel`)."""
        x = self.euler_state
        return np.concatenate([x[0:8], x[9:]])


def euler_model_at(model: EulerModel | QuaternionModel, eq: Equilibrium) -> EulerModel:
    """The Euler form of ``model``, checked to be in the conventions ``eq`` was found in."""
    if not isinstance(model, EulerModel | QuaternionModel):
        raise TypeError(
            f"model: expected an EulerModel or QuaternionModel, got {type(model).__name__}"
        )
    if model.conventions != eq.conventions:
        raise ValueError(f"eq: found in {eq.conventions}, but the model is in {model.conventions}")
    return model.euler()


class _Problem(eqx.Module):
    """The equations in the unknowns z = (phi, theta, psi_dot / rate_scale, Omega / rotor_scale);
    a true equilibrium is the point with z[2] = 0, so both searches share one compiled call."""

    model: QuaternionModel
    rotor_scale: Array
    rate_scale: Array

    def point(self, z: Array) -> tuple[Array, Array]:
        """(quaternion state, torques) of the unknowns z."""
        n = self.model.n_inputs
        phi, theta = z[0], z[1]
        Omega = z[-n:] * self.rotor_scale
        e = quaternion_from_euler(jnp.array([phi, theta, 0.0]))
        omega = z[2] * self.rate_scale * vertical_in_body(phi, theta)
        x = jnp.concatenate([jnp.zeros(6), e, omega, Omega])
        f, g = traced_affine(self.model, x)  # the trace that F(x, u) below reuses
        u = jnp.linalg.solve(g[13:], -f[13:])
        return x, u

    def residual(self, z: Array) -> tuple[Array, tuple[Array, Array, Array]]:
        """The scaled equations, and (themselves, the state, the torques) as aux."""
        af = self.model.airframe
        x, u = self.point(z)
        x_dot = self.model.F(x, u)
        g_scale = jnp.where(af.gravity > 0, af.gravity, 1.0)
        arm = jnp.maximum(jnp.max(jnp.linalg.norm(af.positions, axis=1)), 1e-3)
        r = jnp.concatenate(
            [x_dot[3:6] / g_scale, af.inertia @ x_dot[10:13] / (af.mass * g_scale * arm)]
        )
        return r, (r, x, u)

    def evaluate(self, z: Array) -> tuple[Array, ...]:
        """(residual, its Jacobian, quaternion state, torques, Euler state) at z, from one trace
        of the model: one compiled call per model structure, for every seed of both searches
        and for the reported point."""
        J, (r, x, u) = jax.jacfwd(self.residual, has_aux=True)(z)
        return r, J, x, u, euler_state_from_quaternion_state(x)


def _seeds(af: Airframe, reaction: Reaction, spinning: bool, n_random: int, seed: int):
    """Initial guesses: the thrust-weighted mean axis vertical, then random tilts."""
    A = np.asarray(af.axes)
    k = np.asarray(af.thrust_coefficients)
    h = np.asarray(af.handedness)
    b0 = (k[:, None] * A).sum(axis=0)
    b0 = b0 / np.linalg.norm(b0) if np.linalg.norm(b0) > 0 else np.array([0.0, 0.0, 1.0])
    g = float(af.gravity) or 1.0
    lift = float(np.sum(k * np.abs(A @ b0))) or float(np.sum(k)) or 1.0
    Omega_h = np.sqrt(float(af.mass) * g / lift) if lift > 0 else 1.0
    rng = np.random.default_rng(seed)
    tilts = [(float(np.arctan2(b0[1], b0[2])), float(-np.arcsin(np.clip(b0[0], -1, 1))))]
    tilts += [(rng.uniform(-np.pi, np.pi), rng.uniform(-1.3, 1.3)) for _ in range(n_random)]
    # Spin estimate: the arm moment about the vertical over the body drag about it.
    C = np.cross(np.asarray(af.positions), A)
    F = h * k * Omega_h**2
    drive = float(
        b0
        @ (
            C.T @ F
            - (2.0 if reaction == "paper" else 1.0) * A.T @ (np.asarray(af.rotor_drags) * Omega_h)
        )
    )
    damping = float(b0 @ np.asarray(af.body_drag) @ b0) + float(
        np.sum(np.asarray(af.rotor_drags) * (A @ b0) ** 2)
    )
    rate_scale = abs(drive) / damping if damping > 0 and drive != 0 else 1.0
    rates = [1.0, -1.0, 0.1, 0.0] if spinning else [None]
    z0 = []
    for phi, theta in tilts:
        for r in rates:
            z = [phi, theta] + ([r * np.sign(drive or 1.0)] if spinning else []) + list(h)
            z0.append(np.array(z, dtype=float))
    return z0, Omega_h, max(rate_scale, 1e-3), b0


def _solve(
    model: EulerModel | QuaternionModel,
    *,
    spinning: bool,
    n_random: int,
    seed: int,
    tolerance: float,
) -> Equilibrium:
    if not isinstance(model, EulerModel | QuaternionModel):
        raise TypeError(
            f"model: expected an EulerModel or QuaternionModel, got {type(model).__name__}"
        )
    model = model.quaternion()  # the search runs on the quaternion form (no gimbal lock)
    airframe, reaction, rotor_drag = model.airframe, model.reaction, model.rotor_drag
    seeds, Omega_h, rate_scale, b0 = _seeds(airframe, reaction, spinning, n_random, seed)
    n_primary = len(seeds) // (n_random + 1)
    problem = unnamed(_Problem(model, jnp.asarray(Omega_h), jnp.asarray(rate_scale)))
    equations = search_equations(problem, spinning)
    candidates = []
    for z0 in seeds:
        # Seeds come upright first: once one of those converges, the random tilts are not needed.
        if (
            candidates
            and len(candidates) >= n_primary
            and min(c[0] for c in candidates) < tolerance
        ):
            break
        method = "lm" if len(z0) <= 6 else "trf"
        try:
            sol = scipy.optimize.least_squares(
                equations.residual,
                z0,
                jac=equations.jacobian,
                method=method,
                xtol=1e-15,
                ftol=1e-15,
                gtol=1e-15,
                max_nfev=2000,
            )
        except ValueError:  # non-finite residual at some trial point
            sol = None
        r = float(np.linalg.norm(sol.fun)) if sol is not None else np.inf
        candidates.append((r, sol.x if sol is not None else z0))
    candidates = [c for c in candidates if np.isfinite(c[0])]
    if not candidates:
        raise RuntimeError("equilibrium search: every seed produced non-finite residuals")

    def uprightness(z: np.ndarray) -> float:
        return float(vertical_in_body(z[0], z[1], np) @ b0)

    found = [c for c in candidates if c[0] < tolerance]
    if found:
        r, z = max(
            found, key=lambda c: (round(uprightness(c[1]), 9), -abs(c[1][2]) if spinning else 0)
        )
    else:
        r, z = min(candidates, key=lambda c: c[0])
    _, _, x, u, xe = equations.evaluate(z)
    kind = "relative equilibrium" if spinning else "equilibrium"
    yaw_rate = float(z[2] * rate_scale) if spinning else 0.0
    reason = None if found else no_equilibrium_reason(model, spinning)
    search = (
        f"the smallest scaled residual over {len(candidates)} seeds is {r:.3e} (>= {tolerance:.0e})"
    )
    if found:
        message = f"{kind} found: scaled residual {r:.2e} < {tolerance:.0e}"
    elif reason is not None:
        message = f"no {kind} exists for these parameters: {reason}; {search}"
    else:
        message = (
            f"the {kind} search did not converge: {search}; none was found, which does not prove "
            "that none exists"
        )
    return Equilibrium(
        kind=kind,
        exists=bool(found),
        residual=r,
        tolerance=tolerance,
        attitude=np.array([z[0], z[1]]),
        yaw_rate=yaw_rate,
        rotor_speeds=x[13:],
        torques=np.asarray(u),
        quaternion_state=x,
        euler_state=xe,
        reaction=reaction,
        rotor_drag=rotor_drag,
        seeds_tried=len(candidates),
        message=message,
        proven=bool(found) or reason is not None,
    )


def no_equilibrium_reason(model: QuaternionModel, spinning: bool) -> str | None:
    """Why ``model`` has no (relative) equilibrium at all, when that can be shown, else None:

    - gravity > 0 and no rotor has thrust (every thrust coefficient 0);
    - an equilibrium at rest of the symmetric trirotor (paper Theorem 1): its hover balances the
      rotor drag only while spinning, at the closed-form psi_dot* != 0, unless k is Eq. 26's.
    """
    af = model.airframe
    if float(af.gravity) > 0 and not np.any(np.asarray(af.thrust_coefficients) > 0):
        return "no rotor has thrust (every thrust coefficient is 0) to carry the weight"
    if spinning:
        return None
    from trirotor.analysis import closed_forms  # sympy: only when the search failed

    try:
        form = closed_forms.trirotor_closed_form(model.reaction, model.rotor_drag)
        values = form.evaluate(af)
    except ValueError:  # not the symmetric trirotor, or no finite closed form
        return None
    if values["yaw_rate"] != 0.0:
        at_rest = values.get("hover_thrust_coefficient")
        when = f"k = {at_rest:.6g} N s^2" if at_rest is not None else "no thrust coefficient"
        return (
            f"the symmetric trirotor hovers only spinning, at psi_dot* = {values['yaw_rate']:.6g} "
            f"rad/s (closed form; paper Theorem 1: at rest only for {when})"
        )
    return None


def find_equilibrium(
    model: EulerModel | QuaternionModel,
    *,
    n_random: int = 8,
    seed: int = 0,
    tolerance: float = RESIDUAL_TOL,
) -> Equilibrium:
    """A true equilibrium of ``model`` (all velocities and rates zero, rotor speeds constant), or
    the report that none exists (paper Eq. 23-26), with the smallest residual found.

    ``model``'s airframe and conventions are used; the result carries both state forms.
    """
    return _solve(model, spinning=False, n_random=n_random, seed=seed, tolerance=tolerance)


def find_relative_equilibrium(
    model: EulerModel | QuaternionModel,
    *,
    n_random: int = 8,
    seed: int = 0,
    tolerance: float = RESIDUAL_TOL,
) -> Equilibrium:
    """The spinning hover of ``model`` (paper Eq. 29): fixed position and tilt, constant yaw rate
    and rotor speeds. Among solutions, the most upright one (thrust direction closest to
    vertical) and then the slowest spin is returned.

    ``model``'s airframe and conventions are used.
    """
    return _solve(model, spinning=True, n_random=n_random, seed=seed, tolerance=tolerance)
