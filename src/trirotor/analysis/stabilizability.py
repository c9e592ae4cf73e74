"""The equilibrium set and the Ishikawa-Sampei verdict on stabilizability (Theorems 1 and 2).

Ishikawa and Sampei (paper ref. 8): where the equilibrium set E = {(x, u) : F(x, u) = 0} is
locally a submanifold, a necessary condition for local asymptotic stabilizability of an
equilibrium by continuous time-invariant state feedback is dim E = number of inputs. dim E is
(n + m) - rank dF/d(x, u), computed by SVD in scaled, dimensionless variables (the singular values
and the tolerance are reported), and the directions that span E are named (x, y, z, psi, ...).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from trirotor.analysis.controllability import jacobians
from trirotor.analysis.equilibria import Equilibrium, find_equilibrium
from trirotor.analysis.scales import euler_scales, time_scale
from trirotor.model.airframe import Airframe, Rotor
from trirotor.model.dynamics import EulerModel, QuaternionModel

__all__ = [
    "EquilibriumSet",
    "StabilizabilityVerdict",
    "equilibrium_set",
    "random_equilibrium_airframe",
    "stabilizability",
]


@dataclass(frozen=True)
class EquilibriumSet:
    """Local structure of E at one equilibrium (Euler form, variables = states then inputs)."""

    dimension: int
    rank: int
    singular_values: np.ndarray
    tolerance: float
    variables: tuple[str, ...]
    directions: tuple[str, ...]
    """Coordinate directions that lie in the tangent space of E."""
    spanned_by_directions: bool
    """True if those coordinate directions span the whole tangent space."""


def equilibrium_set(
    model: EulerModel,
    eq: Equilibrium,
    *,
    rtol: float = 1e-8,
    inputs: Sequence[int] | None = None,
) -> EquilibriumSet:
    """Dimension and spanning directions of the equilibrium set at ``eq`` (a true equilibrium).

    ``inputs``: the (0-based) inputs that are free; the others are held at ``eq.torques`` (a
    failed rotor's zero torque). Default: all.
    """
    af = model.airframe
    keep = list(range(model.n_inputs)) if inputs is None else list(inputs)
    x, u = jnp.asarray(eq.euler_state), jnp.asarray(eq.torques)
    Jx, Ju = jacobians(model.F, x, u)
    sx, su = euler_scales(af, eq)
    Ju, su = np.asarray(Ju)[:, keep], np.asarray(su)[keep]
    T = time_scale(af)[1]
    DF = (T / sx)[:, None] * np.hstack([np.asarray(Jx), np.asarray(Ju)]) * np.concatenate([sx, su])
    _, s, Vt = np.linalg.svd(DF)
    tol = rtol * float(s[0])
    rank = int(np.sum(s > tol))
    null = Vt[rank:].T  # orthonormal basis of the kernel (scaled variables)
    variables = (*model.state_names, *(model.input_names[i] for i in keep))
    directions = tuple(
        name
        for i, name in enumerate(variables)
        if np.linalg.norm(null.T[:, i]) > 1.0 - 1e-9  # e_i lies in span(null)
    )
    return EquilibriumSet(
        dimension=len(variables) - rank,
        rank=rank,
        singular_values=s,
        tolerance=tol,
        variables=variables,
        directions=directions,
        spanned_by_directions=len(directions) == len(variables) - rank,
    )


@dataclass(frozen=True)
class StabilizabilityVerdict:
    """Whether continuous time-invariant feedback can make the equilibrium LAS (necessary test)."""

    equilibrium: Equilibrium
    equilibrium_set: EquilibriumSet | None
    n_inputs: int
    necessary_condition_holds: bool
    verdict: str
    reason: str


def stabilizability(
    model: EulerModel | QuaternionModel,
    *,
    equilibrium: Equilibrium | None = None,
    inputs: Sequence[int] | None = None,
) -> StabilizabilityVerdict:
    """Theorem 1/2 for any model: find an equilibrium, measure E, apply Ishikawa-Sampei.

    ``equilibrium``, if given, is used instead of searching; E is measured in the conventions it
    was found in. ``inputs``: the (0-based) inputs that are free, as for
    :func:`equilibrium_set` (a vehicle with failed rotors); default all.
    """
    eq = equilibrium or find_equilibrium(model)
    airframe = model.airframe
    m = airframe.n_rotors if inputs is None else len(inputs)
    if not eq.exists:
        verdict, reason = (
            ("not LAS: no equilibrium exists", "asymptotic stabilization needs an equilibrium")
            if eq.proven
            else (
                "undecided: the equilibrium search did not converge",
                "no equilibrium was found to test the necessary condition",
            )
        )
        return StabilizabilityVerdict(
            equilibrium=eq,
            equilibrium_set=None,
            n_inputs=m,
            necessary_condition_holds=False,
            verdict=verdict,
            reason=f"{reason}; {eq.message}",
        )
    E = equilibrium_set(EulerModel.from_conventions(airframe, eq.conventions), eq, inputs=inputs)
    spanned = ", ".join(E.directions) + ("" if E.spanned_by_directions else " and others")
    if E.dimension == m:
        return StabilizabilityVerdict(
            eq,
            E,
            m,
            True,
            verdict="necessary condition holds: LAS not ruled out",
            reason=(
                f"dim E = {E.dimension} (spanned by {spanned}) equals the {m} inputs "
                "(Ishikawa-Sampei's condition is necessary, not sufficient)"
            ),
        )
    return StabilizabilityVerdict(
        eq,
        E,
        m,
        False,
        verdict="not LAS by any continuous time-invariant state feedback",
        reason=(
            f"dim E = {E.dimension} (spanned by {spanned}) but there are {m} inputs: "
            "Ishikawa-Sampei's necessary condition dim E = m fails (Theorems 1, 2)"
        ),
    )


def random_equilibrium_airframe(seed: int, n_rotors: int = 3) -> Airframe:
    """A random rotor layout built so that a true equilibrium exists (physical convention).

    Random positions, axes, thrusts F_i > 0, inertia and drag; then the drag torques that cancel
    the thrust moments at rest, D_p,i Omega_i = (A^-1 C F)_i, fix each rotor's drag coefficient
    and turning direction (handedness makes its thrust positive), and the mass is |A F| / g.
    Used to show Theorem 2's generality.
    """
    if n_rotors != 3:
        raise ValueError(f"n_rotors: the construction needs exactly 3 rotors, got {n_rotors}")
    rng = np.random.default_rng(seed)
    while True:
        axes = rng.normal(size=(3, 3))
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        if abs(np.linalg.det(axes)) > 0.3:
            break
    positions = rng.normal(size=(3, 3))
    positions *= rng.uniform(0.08, 0.2, size=(3, 1)) / np.linalg.norm(
        positions, axis=1, keepdims=True
    )
    k = rng.uniform(0.5e-7, 3e-7, size=3)
    F = rng.uniform(0.2, 0.8, size=3)
    C = np.cross(positions, axes)  # moment per unit thrust, rows
    c = np.linalg.solve(axes.T, C.T @ F)  # D_p,i Omega_i
    speed = np.sqrt(F / k)
    Omega = np.sign(c) * speed
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I1, I2 = rng.uniform(3e-4, 8e-4, size=2)
    I3 = rng.uniform(max(I1, I2) * 0.5, (I1 + I2) * 0.95)
    rotors = [
        Rotor(
            position=positions[i],
            axis=axes[i],
            thrust_coefficient=k[i],
            spin_inertia=2e-6,
            drag=abs(c[i]) / speed[i],
            handedness=int(np.sign(Omega[i])) or 1,
        )
        for i in range(3)
    ]
    g = 9.81
    return Airframe(
        mass=float(np.linalg.norm(axes.T @ F)) / g,
        inertia=Q @ np.diag([I1, I2, I3]) @ Q.T,
        body_drag=np.diag(rng.uniform(1e-3, 8e-3, size=3)),
        rotors=rotors,
        gravity=g,
        name=f"random-{seed}",
    )
