"""What flight remains after rotors fail: the degraded vehicle's hovers, verdict and margins.

A failed rotor is *stopped*: its motor torque is zero and it turns only as its drag and the body
let it (with absolute rotor drag it comes to rest in inertial space, Omega_i = -a_i . omega).
The degraded vehicle keeps every state of the intact one; only the failed rotors' inputs are gone.

Hovers are searched as in :mod:`trirotor.analysis.equilibria` (fixed position, constant tilt,
spin psi_dot* about the inertial vertical, constant rotor speeds), with two additions:

- each failed rotor's torque is an equation, tau_i = 0;
- **rotors do not reverse**: every working rotor keeps its thrust h_i k_i sgn(Omega_i) Omega_i^2
  >= 0 (its speed on the side its handedness gives lift), unless it is named ``reversible``.

The search maximises the *thrust margin*, the smallest thrust among the working rotors over m g,
subject to the hover equations (SLSQP, exact JAX Jacobians). Where the hovers form a family (its
dimension is that of the kernel of the equations' Jacobian) the best-margin member is returned.
The spin axis is omega* = psi_dot* R^T e_z: the angular velocity of every hover found is parallel
to gravity, the structure of Mueller and D'Andrea's relaxed hovers ("Stability and control of a
quadrocopter despite the complete loss of one, two, or three propellers", ICRA 2014; "Relaxed
hover solutions for multicopters", IJRR 2016). Where a hover exists only at zero margin, the
rotors at zero thrust are stopped deliberately and the vehicle analysed again, as Mueller and
D'Andrea turn off the propeller opposite a lost one and fly on the remaining pair.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.optimize

from trirotor.analysis.controllability import (
    ControllabilityReport,
    controllability,
    yaw_free_linearization,
)
from trirotor.analysis.equilibria import RESIDUAL_TOL, Equilibrium, vertical_in_body
from trirotor.analysis.stabilizability import StabilizabilityVerdict, stabilizability
from trirotor.model.airframe import unnamed
from trirotor.model.dynamics import (
    EulerModel,
    QuaternionModel,
    euler_state_from_quaternion_state,
)
from trirotor.model.rotation import quaternion_from_euler

__all__ = [
    "FailureAnalysis",
    "FailureError",
    "Hover",
    "analyze_failure",
    "check_failed",
    "failure_sets",
]

MARGIN_TOL = 1e-6
"""Thrust margin (smallest working thrust over m g) below which a hover has zero margin."""


class FailureError(ValueError):
    """A failure set is invalid; the message names it and the valid range."""


def check_failed(n_rotors: int, failed: Sequence[int]) -> tuple[int, ...]:
    """The failure set as sorted 1-based rotor numbers, validated against ``n_rotors``."""
    failed = [int(i) for i in failed]
    if not failed:
        raise FailureError("failed: name at least one rotor (1-based)")
    bad = [i for i in failed if not 1 <= i <= n_rotors]
    if bad:
        raise FailureError(f"failed: rotor(s) {bad} do not exist; valid rotors are 1..{n_rotors}")
    dup = sorted({i for i in failed if failed.count(i) > 1})
    if dup:
        raise FailureError(f"failed: rotor(s) {dup} named more than once")
    if len(failed) == n_rotors:
        raise FailureError(f"failed: all {n_rotors} rotors failed; at least one must work")
    return tuple(sorted(failed))


def failure_sets(n_rotors: int, *, max_size: int = 3) -> list[tuple[int, ...]]:
    """Every single rotor, pair and (up to ``max_size``) larger set that leaves a rotor working."""
    top = min(max_size, n_rotors - 1)
    return [c for k in range(1, top + 1) for c in combinations(range(1, n_rotors + 1), k)]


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


@dataclass(frozen=True)
class FailureAnalysis:
    """The degraded vehicle: hovers at rest and spinning, verdict, controllability, margins."""

    airframe_name: str
    n_rotors: int
    failed: tuple[int, ...]
    """1-based numbers of the failed (stopped) rotors."""
    equilibrium: Hover
    """The non-spinning hover (psi_dot* = 0)."""
    relaxed_hover: Hover
    """The spinning hover (psi_dot* free)."""
    verdict: StabilizabilityVerdict
    """Theorem 1/2 (Ishikawa-Sampei) on the working inputs."""
    controllability: ControllabilityReport | None
    """Yaw-free linearization at the flown hover, working inputs only."""
    stabilizable: bool
    """Every uncontrollable mode of that linearization has Re < 0."""
    restored: FailureAnalysis | None
    """Where the hover exists only at zero margin: the vehicle with the zero-thrust rotors
    stopped as well."""

    @property
    def working(self) -> tuple[int, ...]:
        return tuple(i for i in range(1, self.n_rotors + 1) if i not in self.failed)

    @property
    def flown(self) -> Hover | None:
        """The hover a recovery flies: at rest if it has margin (no spin where none is needed),
        else spinning if that has margin, else None."""
        for h in (self.equilibrium, self.relaxed_hover):
            if h.exists and not h.zero_margin:
                return h
        return None

    @property
    def summary(self) -> str:
        """One sentence: what flight remains."""
        h, rest = self.flown, self.equilibrium
        if h is not None and h is not rest and rest.exists:
            rotors = list(_zero_thrust_rotors(self, rest))
            return (
                f"a non-spinning hover exists only at zero margin (rotor(s) {rotors} at zero "
                f"thrust); {self._flown_text(h)}"
            )
        if h is not None:
            return self._flown_text(h)
        zero = [h for h in (self.equilibrium, self.relaxed_hover) if h.solves]
        if not zero:
            return "no hover remains, at rest or spinning"
        rotors = _zero_thrust_rotors(self, zero[0])
        F = ", ".join(f"{zero[0].thrusts[i - 1] / zero[0].weight:.3g}" for i in rotors)
        text = (
            f"a hover exists only at zero margin (rotor(s) {list(rotors)} at zero thrust)"
            if zero[0].exists
            else f"a hover exists only with rotor(s) {list(rotors)} reversed (thrust {F} m g)"
        )
        r = self.restored
        if r is not None and r.flown is not None:
            text += f"; stopping rotor(s) {list(rotors)} restores margin: {r.summary}"
        elif r is not None:
            text += f"; stopping rotor(s) {list(rotors)} does not restore it: {r.summary}"
        return text

    def _flown_text(self, h: Hover) -> str:
        spin = h.equilibrium.yaw_rate
        what = (
            "a non-spinning hover remains"
            if h is self.equilibrium
            else f"only a spinning (relaxed) hover remains, psi_dot* = {spin:.4g} rad/s"
        )
        fam = f", a {h.family_dimension}-dimensional family" if h.family_dimension else ""
        ok = "" if self.stabilizable else "; its linearization is NOT stabilizable"
        return f"{what}{fam}, thrust margin {h.thrust_margin:.3g} m g{ok}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready numbers."""

        def hover(h: Hover) -> dict[str, Any]:
            e = h.equilibrium
            return {
                "exists": h.exists,
                "solves_without_sign_limits": h.solves,
                "message": e.message,
                "residual": e.residual,
                "yaw_rate": e.yaw_rate,
                "spin_axis_body": h.spin_axis.tolist(),
                "phi": float(e.attitude[0]),
                "theta": float(e.attitude[1]),
                "tilt": h.tilt,
                "body_z_tilt": h.body_z_tilt,
                "rotor_speeds": e.rotor_speeds.tolist(),
                "torques": e.torques.tolist(),
                "thrusts": h.thrusts.tolist(),
                "thrust_margin": h.thrust_margin,
                "family_dimension": h.family_dimension,
                "speed_ratio": h.speed_ratio,
                "torque_ratio": h.torque_ratio,
            }

        c = self.controllability
        return {
            "airframe": self.airframe_name,
            "failed": list(self.failed),
            "working": list(self.working),
            "summary": self.summary,
            "equilibrium": hover(self.equilibrium),
            "relaxed_hover": hover(self.relaxed_hover),
            "stabilizability": {
                "verdict": self.verdict.verdict,
                "reason": self.verdict.reason,
                "n_inputs": self.verdict.n_inputs,
            },
            "controllability": None
            if c is None
            else {
                "model": "yaw-free, working inputs, at the hover flown",
                "n_states": c.n_states,
                "kalman_rank": c.kalman_rank,
                "pbh_rank": c.pbh_rank,
                "uncontrollable_modes": [
                    [float(v.real), float(v.imag)]
                    for v in np.asarray(c.uncontrollable_modes, dtype=complex)
                ],
            },
            "stabilizable": self.stabilizable,
            "restored": None if self.restored is None else self.restored.to_dict(),
        }


def _zero_thrust_rotors(a: FailureAnalysis, hover: Hover) -> tuple[int, ...]:
    return tuple(i for i in a.working if hover.thrusts[i - 1] < MARGIN_TOL * hover.weight)


class _Problem(eqx.Module):
    """Unknowns z = [phi, theta, (psi_dot / rate_scale), Omega / Omega_h]; see module doc."""

    model: QuaternionModel
    spinning: bool = eqx.field(static=True)
    failed: jax.Array
    """1.0 for a failed rotor, 0.0 for a working one (an array: one compile per structure)."""
    rotor_scale: jax.Array
    rate_scale: jax.Array
    torque_scale: jax.Array

    def point(self, z: jax.Array) -> tuple[jax.Array, jax.Array]:
        n = self.model.n_inputs
        phi, theta = z[0], z[1]
        rate = z[2] * self.rate_scale if self.spinning else 0.0
        Omega = z[-n:] * self.rotor_scale
        e = quaternion_from_euler(jnp.array([phi, theta, 0.0]))
        x = jnp.concatenate([jnp.zeros(6), e, rate * vertical_in_body(phi, theta), Omega])
        f, g = self.model.affine(x)
        return x, jnp.linalg.solve(g[13:], -f[13:])  # the torques that hold Omega constant

    def residual(self, z: jax.Array) -> jax.Array:
        af = self.model.airframe
        x, u = self.point(z)
        x_dot = self.model.F(x, u)
        arm = jnp.maximum(jnp.max(jnp.linalg.norm(af.positions, axis=1)), 1e-3)
        mg = af.mass * af.gravity
        return jnp.concatenate(
            [
                x_dot[3:6] / af.gravity,
                af.inertia @ x_dot[10:13] / (mg * arm),
                self.failed * u / self.torque_scale,
            ]
        )

    def lift(self, z: jax.Array) -> jax.Array:
        """Thrusts over k_i Omega_h^2 (dimensionless), every rotor."""
        Omega = z[-self.model.n_inputs :]
        return self.model.airframe.handedness * Omega * jnp.abs(Omega)


@eqx.filter_jit
def _residual(p: _Problem, z: jax.Array) -> jax.Array:
    return p.residual(z)


@eqx.filter_jit
def _residual_jacobian(p: _Problem, z: jax.Array) -> jax.Array:
    return jax.jacfwd(p.residual)(z)


@eqx.filter_jit
def _lift_jacobian(p: _Problem, z: jax.Array) -> jax.Array:
    return jax.jacfwd(p.lift)(z)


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


def _hover(
    model: QuaternionModel,
    failed: tuple[int, ...],
    reversible: tuple[int, ...],
    *,
    spinning: bool,
    seed: int,
) -> Hover:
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
    p = unnamed(_Problem(model, spinning, mask, *scales))
    mg = float(af.mass * af.gravity)
    k = np.asarray(af.thrust_coefficients)
    # lift in units of k_i Omega_h^2; margin s in units of m g.
    lift_scale = k[bounded] * speed**2 / mg

    all_rows = [*range(6), *(6 + i for i in f0)]  # the working rotors' torque rows are zero
    rows = all_rows

    def independent(z: np.ndarray) -> list[int]:
        """The rows of the hover equations that are independent at z (SLSQP fails on
        redundant equality constraints, as a symmetric airframe's are)."""
        J = np.asarray(_residual_jacobian(p, jnp.asarray(z)))[all_rows]
        _, R, piv = scipy.linalg.qr(J.T, pivoting=True)
        d = np.abs(np.diag(R))
        return sorted(all_rows[i] for i in piv[: int(np.sum(d > 1e-8 * d[0]))])

    def eq(v: np.ndarray) -> np.ndarray:
        return np.asarray(_residual(p, jnp.asarray(v[:-1])))[rows]

    def eq_jac(v: np.ndarray) -> np.ndarray:
        J = np.asarray(_residual_jacobian(p, jnp.asarray(v[:-1])))[rows]
        return np.hstack([J, np.zeros((len(rows), 1))])

    def ineq(v: np.ndarray) -> np.ndarray:
        return np.asarray(p.lift(jnp.asarray(v[:-1])))[bounded] * lift_scale - v[-1]

    def ineq_jac(v: np.ndarray) -> np.ndarray:
        J = np.asarray(_lift_jacobian(p, jnp.asarray(v[:-1])))[bounded] * lift_scale[:, None]
        return np.hstack([J, -np.ones((len(bounded), 1))])

    def polish(z: np.ndarray) -> np.ndarray:
        return scipy.optimize.least_squares(
            lambda z: np.asarray(_residual(p, jnp.asarray(z))),
            z,
            jac=lambda z: np.asarray(_residual_jacobian(p, jnp.asarray(z))),
            method="lm",
            xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200,
        ).x  # fmt: skip

    # Speeds of non-reversing working rotors stay on their lift side (simple bounds).
    side = {1.0: (0.0, None), -1.0: (None, 0.0)}
    h = np.asarray(af.handedness)
    bounds = (
        [(None, None)] * (3 if spinning else 2)
        + [side[float(h[i])] if i in bounded else (None, None) for i in range(n)]
        + [(None, 1.0)]
    )

    rng = np.random.default_rng(seed)
    best: tuple[float, float, np.ndarray] | None = None  # (residual, -margin, z)
    margins: list[float] = []  # of the seeds that solved the hover equations
    tried = 0
    for z0 in _seeds(model, working, spinning, rng):
        if len(margins) >= 2 and abs(margins[0] - margins[1]) < MARGIN_TOL:
            break  # two seeds found the same best margin
        tried += 1
        try:
            # A point on the hover equations first (LM); where it solves them, the best margin
            # from it (SLSQP), then the equations polished again.
            candidates = [polish(z0)]
            if np.linalg.norm(_residual(p, jnp.asarray(candidates[0]))) < RESIDUAL_TOL:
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
            r = float(np.linalg.norm(_residual(p, jnp.asarray(z))))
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
    if best is None:
        raise RuntimeError("failure hover search: every seed produced non-finite residuals")
    z = best[2]
    r = float(np.linalg.norm(_residual(p, jnp.asarray(z))))
    solves = r < RESIDUAL_TOL
    exists = solves and -best[1] > -MARGIN_TOL
    x, u = (np.asarray(a) for a in p.point(jnp.asarray(z)))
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
    J = np.asarray(_residual_jacobian(p, jnp.asarray(z)))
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


def _working_linearization(model: EulerModel, eq: Equilibrium, failed: tuple[int, ...]):
    """Yaw-free linearization at ``eq`` with the failed rotors' inputs removed."""
    lin = yaw_free_linearization(model, eq)
    keep = [i for i in range(model.n_inputs) if i + 1 not in failed]
    return dataclasses.replace(
        lin,
        B=lin.B[:, keep],
        u0=lin.u0[keep],
        input_names=tuple(lin.input_names[i] for i in keep),
    )


def analyze_failure(
    model: EulerModel | QuaternionModel,
    failed: Sequence[int],
    *,
    reversible: Sequence[int] = (),
    seed: int = 0,
    restore: bool = True,
) -> FailureAnalysis:
    """What flight remains when the rotors ``failed`` (1-based) stop (see module doc).

    ``reversible`` names (1-based) rotors allowed to push both ways; the others never reverse.
    ``restore``: where a hover exists only at zero margin, also analyse the vehicle with the
    zero-thrust rotors stopped (:attr:`FailureAnalysis.restored`).
    """
    if not isinstance(model, EulerModel | QuaternionModel):
        raise TypeError(
            f"model: expected an EulerModel or QuaternionModel, got {type(model).__name__}"
        )
    n = model.n_inputs
    failed = check_failed(n, failed)
    reversible = tuple(int(i) for i in reversible)
    if any(not 1 <= i <= n for i in reversible):
        raise FailureError(f"reversible: rotors must be in 1..{n}, got {list(reversible)}")
    q = model.quaternion()
    rest = _hover(q, failed, reversible, spinning=False, seed=seed)
    spin = _hover(q, failed, reversible, spinning=True, seed=seed)
    euler = model.euler()
    working = tuple(i for i in range(n) if i + 1 not in failed)
    verdict = stabilizability(euler, equilibrium=rest.equilibrium, inputs=working)
    flown = next((h for h in (rest, spin) if h.exists and not h.zero_margin), None)
    at = flown or next((h for h in (rest, spin) if h.exists), None)
    ctrb = None
    stabilizable = False
    if at is not None:  # controllability where the vehicle can hover (zero margin included)
        ctrb = controllability(_working_linearization(euler, at.equilibrium, failed))
        stabilizable = bool(np.all(ctrb.uncontrollable_modes.real < 0))
    analysis = FailureAnalysis(
        airframe_name=model.airframe.name, n_rotors=n, failed=failed, equilibrium=rest,
        relaxed_hover=spin, verdict=verdict, controllability=ctrb, stabilizable=stabilizable,
        restored=None,
    )  # fmt: skip
    at = at or next((h for h in (rest, spin) if h.solves), None)
    if flown is None and at is not None and restore:
        stop = _zero_thrust_rotors(analysis, at)
        if stop and len(failed) + len(stop) < n:
            more = analyze_failure(
                model, failed + stop, reversible=reversible, seed=seed, restore=False
            )
            analysis = dataclasses.replace(analysis, restored=more)
    return analysis
