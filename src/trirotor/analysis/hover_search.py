"""The hover search of a vehicle with stopped rotors (:mod:`trirotor.analysis.failure`).

Unknowns: the tilt (phi, theta; psi = 0), the spin psi_dot* (spinning hovers only) and every
rotor speed; the torques follow from Omega_dot = 0. Equations: xi_ddot = 0 and omega_dot = 0
(scaled as in :mod:`trirotor.analysis.equilibria`) and tau_i = 0 for each stopped rotor.
Levenberg-Marquardt to a point on them, SLSQP for the best thrust margin from it (the working
non-reversible rotors' speeds bounded to their lift side), Levenberg-Marquardt again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.optimize

from trirotor.analysis.equilibria import RESIDUAL_TOL, Equilibrium, vertical_in_body
from trirotor.analysis.search import search_equations
from trirotor.model.airframe import unnamed
from trirotor.model.dynamics import QuaternionModel, euler_state_from_quaternion_state
from trirotor.model.rotation import quaternion_from_euler

__all__ = ["MARGIN_TOL", "Hover", "find_hover"]

MARGIN_TOL = 1e-6
"""Thrust margin (smallest working thrust over m g) below which a hover has zero margin."""


@dataclass(frozen=True)
class Hover:
    """The best-margin hover of a degraded vehicle (or the best attempt when none exists)."""

    exists: bool
    """The hover equations hold and no working rotor reverses."""
    solves: bool
    """The hover equations hold (some working rotor may then need negative thrust)."""
    equilibrium: Equilibrium
    """Its states and torques (failed rotors' torques are zero to the tolerance)."""
    thrusts: np.ndarray
    """Rotor thrusts (N); failed rotors included."""
    thrust_margin: float
    """Smallest thrust among the working non-reversible rotors over m g."""
    family_dimension: int
    """Dimension of the set of hovers through this one (0: isolated)."""
    spin_axis: np.ndarray
    """Unit angular velocity in the body (R^T e_z times the sign of the spin); 0 at rest."""
    tilt: float
    """Angle (rad) between the thrust direction sum F_i a_i and the body's vertical R^T e_z."""
    body_z_tilt: float
    """Angle (rad) between body z and the inertial vertical."""
    speed_ratio: float
    """Largest working |Omega*| over the intact vehicle's hover speed (rotor speed margin)."""
    torque_ratio: float
    """Largest working |tau*| over the intact vehicle's largest hover torque (torque margin)."""
    weight: float
    """m g (N)."""

    @property
    def zero_margin(self) -> bool:
        return self.exists and self.thrust_margin < MARGIN_TOL


class _Problem(eqx.Module):
    """Unknowns z = [phi, theta, psi_dot / rate_scale, Omega / Omega_h]; see module doc. Every
    field is an array, so one compile serves every failure set of an airframe, at rest and
    spinning."""

    model: QuaternionModel
    spinning: jax.Array
    """1.0 spinning, 0.0 at rest (psi_dot = 0 whatever z[2])."""
    failed: jax.Array
    """1.0 for a failed rotor, 0.0 for a working one."""
    rotor_scale: jax.Array
    rate_scale: jax.Array
    torque_scale: jax.Array

    def point(self, z: jax.Array) -> tuple[jax.Array, jax.Array]:
        n = self.model.n_inputs
        phi, theta = z[0], z[1]
        rate = z[2] * self.rate_scale * self.spinning
        Omega = z[-n:] * self.rotor_scale
        e = quaternion_from_euler(jnp.array([phi, theta, 0.0]))
        x = jnp.concatenate([jnp.zeros(6), e, rate * vertical_in_body(phi, theta), Omega])
        f, g = self.model.affine(x)
        return x, jnp.linalg.solve(g[13:], -f[13:])  # the torques that hold Omega constant

    def residual(self, z: jax.Array) -> tuple[jax.Array, tuple[jax.Array, ...]]:
        """The scaled hover equations, and (themselves, the state, the torques) as aux."""
        af = self.model.airframe
        x, u = self.point(z)
        x_dot = self.model.F(x, u)
        arm = jnp.maximum(jnp.max(jnp.linalg.norm(af.positions, axis=1)), 1e-3)
        mg = af.mass * af.gravity
        r = jnp.concatenate(
            [
                x_dot[3:6] / af.gravity,
                af.inertia @ x_dot[10:13] / (mg * arm),
                self.failed * u / self.torque_scale,
            ]
        )
        return r, (r, x, u)

    def evaluate(self, z: jax.Array) -> tuple[jax.Array, ...]:
        """(residual, its Jacobian, state, torques) at z."""
        J, (r, x, u) = jax.jacfwd(self.residual, has_aux=True)(z)
        return r, J, x, u


SCREEN_EVALUATIONS = 30
STALLED_GRADIENT = 1e-4
"""The screen: each seed first gets a short Levenberg-Marquardt run (:data:`SCREEN_EVALUATIONS`
residuals). A seed that ends it at a stationary point of |r|^2 with r != 0 (|J^T r| / (|J| |r|)
below :data:`STALLED_GRADIENT`, the residual above :data:`RESIDUAL_TOL`) sits in a local
minimum off the equations and is not run through the full pipeline, which would spend its
evaluation limit there (the trirotor's searches with a rotor stopped: every seed stalls at
0.51-0.71). Every other seed is searched from its start exactly as without the screen."""


def _stalled(r: np.ndarray, J: np.ndarray) -> bool:
    """A stationary point of |r|^2 off the equations (see :data:`STALLED_GRADIENT`)."""
    size = float(np.linalg.norm(r))
    if not np.isfinite(size) or size < RESIDUAL_TOL:
        return False
    return float(np.linalg.norm(J.T @ r)) < STALLED_GRADIENT * float(np.linalg.norm(J)) * size


def _nominal(model: QuaternionModel) -> tuple[float, float]:
    """(hover speed, largest |torque|) of the intact vehicle: equal thrusts along the mean axis."""
    af = model.airframe
    A = np.asarray(af.axes)
    k = np.asarray(af.thrust_coefficients)
    b = A.sum(axis=0)
    b = b / np.linalg.norm(b) if np.linalg.norm(b) > 0 else np.array([0.0, 0.0, 1.0])
    lift = float(np.sum(k * np.abs(A @ b)))
    speed = float(np.sqrt(float(af.mass) * float(af.gravity) / lift))
    drag = float(np.max(np.asarray(af.rotor_drags)))
    return speed, max(drag * speed, 1e-12)


def _seeds(model: QuaternionModel, working: list[int], spinning: bool, rng) -> list[np.ndarray]:
    af = model.airframe
    A = np.asarray(af.axes)[working]
    h = np.asarray(af.handedness)
    b = A.sum(axis=0)
    b = b / np.linalg.norm(b) if np.linalg.norm(b) > 0 else np.array([0.0, 0.0, 1.0])
    tilts = [(float(np.arctan2(b[1], b[2])), float(-np.arcsin(np.clip(b[0], -1, 1))))]
    tilts += [(rng.uniform(-np.pi, np.pi), rng.uniform(-1.3, 1.3)) for _ in range(4)]
    w = np.zeros(af.n_rotors)
    w[working] = h[working] * np.sqrt(af.n_rotors / len(working))
    rates = [1.0, -1.0, 0.3, -0.3] if spinning else [None]
    return [
        np.array([phi, theta, *([r] if spinning else []), *w], dtype=float)
        for phi, theta in tilts
        for r in rates
    ]


def find_hover(
    model: QuaternionModel,
    failed: tuple[int, ...],
    reversible: tuple[int, ...],
    *,
    spinning: bool,
    seed: int,
) -> Hover:
    """The best-margin hover of ``model`` with the rotors ``failed`` (1-based) stopped, at rest
    or ``spinning``; ``reversible`` (1-based) rotors may push both ways (module doc)."""
    af = model.airframe
    n = af.n_rotors
    f0 = tuple(i - 1 for i in failed)
    working = [i for i in range(n) if i not in f0]
    bounded = [i for i in working if i + 1 not in reversible]
    speed, torque = _nominal(model)
    drive = float(np.max(np.abs(np.cross(np.asarray(af.positions), np.asarray(af.axes)))))
    drive *= float(np.max(np.asarray(af.thrust_coefficients))) * speed**2
    damping = float(np.max(np.linalg.eigvalsh(np.asarray(af.body_drag))))
    damping += float(np.sum(np.asarray(af.rotor_drags)))
    rate_scale = max(drive / damping, 1e-3) if damping > 0 else 1.0
    mask = jnp.asarray([float(i in f0) for i in range(n)])
    scales = (jnp.asarray(speed), jnp.asarray(rate_scale), jnp.asarray(torque))
    p = unnamed(_Problem(model, jnp.asarray(float(spinning)), mask, *scales))
    equations = search_equations(p, spinning)
    evaluate, residual, jacobian = equations.evaluate, equations.residual, equations.jacobian

    def lift(z: np.ndarray) -> np.ndarray:
        """Thrusts over k_i Omega_h^2 (dimensionless) of the bounded rotors, and d/dz."""
        Omega = np.asarray(z)[-n:][bounded]
        J = np.zeros((len(bounded), len(z)))
        J[np.arange(len(bounded)), len(z) - n + np.array(bounded, dtype=int)] = (
            h[bounded] * 2 * np.abs(Omega)
        )
        return h[bounded] * Omega * np.abs(Omega), J

    mg = float(af.mass * af.gravity)
    h = np.asarray(af.handedness)
    k = np.asarray(af.thrust_coefficients)
    # lift in units of k_i Omega_h^2; margin s in units of m g.
    lift_scale = k[bounded] * speed**2 / mg

    all_rows = [*range(6), *(6 + i for i in f0)]  # the working rotors' torque rows are zero
    rows = all_rows

    def independent(z: np.ndarray) -> list[int]:
        """The rows of the hover equations that are independent at z (SLSQP fails on
        redundant equality constraints, as a symmetric airframe's are)."""
        J = jacobian(z)[all_rows]
        _, R, piv = scipy.linalg.qr(J.T, pivoting=True)
        d = np.abs(np.diag(R))
        return sorted(all_rows[i] for i in piv[: int(np.sum(d > 1e-8 * d[0]))])

    def eq(v: np.ndarray) -> np.ndarray:
        return residual(v[:-1])[rows]

    def eq_jac(v: np.ndarray) -> np.ndarray:
        J = jacobian(v[:-1])[rows]
        return np.hstack([J, np.zeros((len(rows), 1))])

    def ineq(v: np.ndarray) -> np.ndarray:
        return lift(v[:-1])[0] * lift_scale - v[-1]

    def ineq_jac(v: np.ndarray) -> np.ndarray:
        J = lift(v[:-1])[1] * lift_scale[:, None]
        return np.hstack([J, -np.ones((len(bounded), 1))])

    def polish(z: np.ndarray, evaluations: int = 200) -> np.ndarray:
        return scipy.optimize.least_squares(
            residual,
            z,
            jac=jacobian,
            method="lm",
            xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=evaluations,
        ).x  # fmt: skip

    # Speeds of non-reversing working rotors stay on their lift side (simple bounds).
    side = {1.0: (0.0, None), -1.0: (None, 0.0)}
    bounds = (
        [(None, None)] * (3 if spinning else 2)
        + [side[float(h[i])] if i in bounded else (None, None) for i in range(n)]
        + [(None, 1.0)]
    )

    rng = np.random.default_rng(seed)
    best: tuple[float, float, np.ndarray] | None = None  # (residual, -margin, z)
    margins: list[float] = []  # of the seeds that solved the hover equations
    tried = 0
    seeds = _seeds(model, working, spinning, rng)
    attempts: list[tuple[float, np.ndarray]] = []  # (residual, z) of the stalled seeds
    for z0 in seeds:
        if len(margins) >= 2 and abs(margins[0] - margins[1]) < MARGIN_TOL:
            break  # two seeds found the same best margin
        tried += 1
        try:
            short = polish(z0, SCREEN_EVALUATIONS)
            if _stalled(residual(short), jacobian(short)):
                attempts.append((float(np.linalg.norm(residual(short))), short))
                continue  # a local minimum off the equations (STALLED_GRADIENT)
            # A point on the hover equations first (LM); where it solves them, the best margin
            # from it (SLSQP), then the equations polished again.
            candidates = [polish(z0)]
            if np.linalg.norm(residual(candidates[0])) < RESIDUAL_TOL:
                z1 = candidates[0]
                rows = independent(z1)
                v0 = np.append(z1, float(np.min(ineq(np.append(z1, 0.0)))) if bounded else 0.0)
                sol = scipy.optimize.minimize(
                    lambda v: -v[-1],
                    v0,
                    jac=lambda v: np.append(np.zeros(len(v) - 1), -1.0),
                    method="SLSQP",
                    constraints=[
                        {"type": "eq", "fun": eq, "jac": eq_jac},
                        {"type": "ineq", "fun": ineq, "jac": ineq_jac},
                    ],
                    bounds=bounds,
                    options={"maxiter": 200, "ftol": 1e-14},
                )
                candidates.append(polish(sol.x[:-1]))
        except (ValueError, np.linalg.LinAlgError):  # non-finite trial point
            continue
        seed_best = None
        for z in candidates:
            r = float(np.linalg.norm(residual(z)))
            if not np.isfinite(r):
                continue
            margin = float(np.min(ineq(np.append(z, 0.0)))) if bounded else np.inf
            key = (0.0 if r < RESIDUAL_TOL else r, -margin)
            if seed_best is None or key < seed_best[:2]:
                seed_best = (*key, z)
        if seed_best is None:
            continue
        if seed_best[0] == 0.0:
            margins = sorted([*margins, -seed_best[1]], reverse=True)
        if best is None or seed_best[:2] < best[:2]:
            best = seed_best
    for r, z in attempts:  # where no seed solved, the closest point is the attempt reported
        if best is None or 0.0 < r < best[0]:
            best = (r, -(float(np.min(ineq(np.append(z, 0.0)))) if bounded else np.inf), z)
    if best is None:
        raise RuntimeError("failure hover search: every seed produced non-finite residuals")
    z = best[2]
    r = float(np.linalg.norm(residual(z)))
    solves = r < RESIDUAL_TOL
    exists = solves and -best[1] > -MARGIN_TOL
    _, J, x, u = evaluate(z)
    rate = float(z[2] * rate_scale) if spinning else 0.0
    kind: Literal["equilibrium", "relative equilibrium"] = (
        "relative equilibrium" if spinning else "equilibrium"
    )
    message = (
        f"{kind} found: scaled residual {r:.2e} < {RESIDUAL_TOL:.0e}"
        if exists
        else f"no {kind} with rotors not reversing: smallest scaled residual {r:.3e}"
        + ("" if r >= RESIDUAL_TOL else f", but a working rotor's thrust is {-best[1]:.2e} m g")
    )
    e = Equilibrium(
        kind=kind, exists=exists, residual=r, tolerance=RESIDUAL_TOL,
        attitude=np.array(z[:2]), yaw_rate=rate, rotor_speeds=x[13:], torques=u,
        quaternion_state=x, euler_state=np.asarray(euler_state_from_quaternion_state(x)),
        reaction=model.reaction, rotor_drag=model.rotor_drag, seeds_tried=tried, message=message,
    )  # fmt: skip
    thrusts = np.asarray(model.thrusts(jnp.asarray(x[13:])))
    margin = float(thrusts[bounded].min() / mg) if bounded else np.inf
    sv = np.linalg.svd(J, compute_uv=False)
    rank = int(np.sum(sv > 1e-8 * sv[0]))
    vertical = np.asarray(vertical_in_body(z[0], z[1]))
    F_dir = np.asarray(af.axes).T @ thrusts
    tilt = float(np.arccos(np.clip(F_dir @ vertical / np.linalg.norm(F_dir), -1.0, 1.0)))
    return Hover(
        exists=exists,
        solves=solves,
        equilibrium=e,
        thrusts=thrusts,
        thrust_margin=margin,
        family_dimension=J.shape[1] - rank,
        spin_axis=np.sign(rate) * vertical if rate != 0 else np.zeros(3),
        tilt=tilt,
        body_z_tilt=float(np.arccos(np.clip(vertical[2], -1.0, 1.0))),
        speed_ratio=float(np.abs(x[13:][working]).max() / speed),
        torque_ratio=float(np.abs(u[working]).max() / torque),
        weight=mg,
    )
