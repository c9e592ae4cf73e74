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
hover solutions for multicopters", IJRR 2016). Where a hover exists only at zero margin (or
the non-spinning one does, while a spinning one keeps margin), the rotors at zero thrust are
stopped deliberately and the vehicle analysed again, as Mueller and D'Andrea turn off the
propeller opposite a lost one and fly on the remaining pair.

The recovery policy (:attr:`FailureAnalysis.recovery`): no spin where none is needed. A
stabilizable non-spinning hover with margin comes first, on the working rotors or with the
zero-thrust ones stopped; a spinning hover only where no such hover remains.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np

from trirotor.analysis.controllability import (
    ControllabilityReport,
    controllability,
    yaw_free_linearization,
)
from trirotor.analysis.equilibria import Equilibrium
from trirotor.analysis.hover_search import MARGIN_TOL, Hover, find_hover
from trirotor.analysis.stabilizability import StabilizabilityVerdict, stabilizability
from trirotor.errors import InputError
from trirotor.model.dynamics import (
    EulerModel,
    QuaternionModel,
)

__all__ = [
    "FailureAnalysis",
    "FailureError",
    "Hover",
    "analyze_failure",
    "check_failed",
    "failure_sets",
]


class FailureError(InputError):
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
    """Where the hover exists only at zero margin, or the non-spinning one does while a
    spinning one keeps margin: the vehicle with the zero-thrust rotors stopped as well."""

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
    def remains(self) -> str:
        """What flight remains on the failed rotors alone: "true hover" (a hover at rest with
        margin), "spinning hover" (only a spinning one with margin) or "none"."""
        h = self.flown
        return "none" if h is None else "true hover" if h is self.equilibrium else "spinning hover"

    @property
    def notes(self) -> tuple[str, ...]:
        """The hovers that exist only at zero margin or only with a working rotor reversed."""
        out = []
        for what, h in (("at rest", self.equilibrium), ("spinning", self.relaxed_hover)):
            if h.zero_margin:
                out.append(f"{what} only at zero margin")
            elif h.solves and not h.exists:
                out.append(f"{what} only with a rotor reversed")
        return tuple(out)

    @property
    def recovery(self) -> FailureAnalysis | None:
        """The vehicle a recovery flies, this one or :attr:`restored` (its :attr:`flown` hover,
        stabilizable): at rest before spinning (no spin where none is needed), this one before
        the restored on a tie; None where neither has a stabilizable hover with margin."""
        both = (a for a in (self, self.restored) if a is not None)
        fly = [a for a in both if a.flown is not None and a.stabilizable]
        return min(fly, key=lambda a: a.flown is not a.equilibrium, default=None)

    @property
    def summary(self) -> str:
        """One sentence: what flight remains, what restores margin, what a recovery flies."""
        h, rest = self.flown, self.equilibrium
        if h is not None and (h is rest or not rest.solves):
            return self._flown_text(h)
        solving = (g for g in (rest, self.relaxed_hover) if g.solves)
        zero = rest if h is not None else next(solving, None)
        if zero is None:
            return "no hover remains, at rest or spinning"
        rotors = list(_zero_thrust_rotors(self, zero))
        F = ", ".join(f"{zero.thrusts[i - 1] / zero.weight:.3g}" for i in rotors)
        what = "a non-spinning hover" if h is not None else "a hover"
        text = (
            f"{what} exists only at zero margin (rotor(s) {rotors} at zero thrust)"
            if zero.exists
            else f"{what} exists only with rotor(s) {rotors} reversed (thrust {F} m g)"
        )
        if h is not None:
            text += f"; {self._flown_text(h)}"
        r = self.restored
        if r is not None:
            verb = "restores margin" if r.flown is not None else "does not restore it"
            text += f"; stopping rotor(s) {rotors} {verb}: {r.summary}"
        if h is not None and r is not None and self.recovery is r:
            text += f"; the recovery stops rotor(s) {rotors}, without spin"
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
            "recovery": None
            if (chosen := self.recovery) is None
            else {"stopped": list(chosen.failed), "yaw_rate": chosen.flown.equilibrium.yaw_rate},
            "restored": None if self.restored is None else self.restored.to_dict(),
        }


def _zero_thrust_rotors(a: FailureAnalysis, hover: Hover) -> tuple[int, ...]:
    return tuple(i for i in a.working if hover.thrusts[i - 1] < MARGIN_TOL * hover.weight)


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
    ``restore``: where a hover exists only at zero margin (or the non-spinning one does, while
    a spinning one keeps margin), also analyse the vehicle with the zero-thrust rotors stopped
    (:attr:`FailureAnalysis.restored`).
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
    rest = find_hover(q, failed, reversible, spinning=False, seed=seed)
    spin = find_hover(q, failed, reversible, spinning=True, seed=seed)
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
    if flown is spin and rest.solves:  # a non-spinning hover, at zero margin or reversed
        at = rest
    if flown is not rest and at is not None and restore:
        stop = _zero_thrust_rotors(analysis, at)
        if stop and len(failed) + len(stop) < n:
            more = analyze_failure(
                model, failed + stop, reversible=reversible, seed=seed, restore=False
            )
            analysis = dataclasses.replace(analysis, restored=more)
    return analysis
