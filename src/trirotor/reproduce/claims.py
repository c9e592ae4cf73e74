"""The claims table: one row per claim of the paper, its verdict decided from computed numbers.

Each ``*_claim`` function takes evidence (typed records of
:mod:`trirotor.reproduce.evidence_types` and the analyses) and returns a :class:`Claim`. The
verdict is a comparison of those numbers with the paper's statement; the text of a row is
formatted from the same numbers. This module holds the claims decided by analysis;
:mod:`trirotor.reproduce.flight_claims` those decided by closed-loop runs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, Literal

from trirotor.analysis.report import AnalysisReport
from trirotor.analysis.stabilizability import StabilizabilityVerdict
from trirotor.analysis.zero_dynamics import ZeroDynamics
from trirotor.reproduce.evidence_types import (
    ClosedForms,
    Eq25Check,
    ModelStructure,
    ReactionTorque,
    Theorem2Layout,
)

__all__ = ["Claim", "Verdict", "verdict_of"]

Verdict = Literal["confirmed", "refuted", "holds only for some parameters"]

RATIO_TOL = 1e-9
"""Relative agreement that counts as "equal" for closed forms evaluated in floating point."""


@dataclass(frozen=True)
class Claim:
    """One row of the claims table."""

    id: str
    where: str
    """Where the paper states it (equation, theorem, section)."""
    statement: str
    """The paper's statement, in one sentence."""
    computed: str
    """What the toolkit computed, formatted from ``data``."""
    verdict: Verdict
    evidence: str
    """Anchor of the report section that holds the evidence."""
    data: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def verdict_of(holds: list[bool]) -> Verdict:
    """All cases hold: confirmed; none: refuted; some: holds only for some parameters."""
    if all(holds):
        return "confirmed"
    if not any(holds):
        return "refuted"
    return "holds only for some parameters"


def _close(a: float, b: float, rtol: float = RATIO_TOL) -> bool:
    return abs(a - b) <= rtol * max(abs(a), abs(b))


def model_claims(structure: ModelStructure) -> list[Claim]:
    s, data = structure, asdict(structure)
    return [
        Claim(
            "states",
            "Eq. 5, 15, 19-22",
            "The trirotor has 15 states in Euler form and 16 (redundant) in quaternion form, "
            "with 3 motor-torque inputs.",
            f"{s.euler_states} Euler states, {s.quaternion_states} quaternion states, "
            f"{s.inputs} inputs",
            verdict_of([s.euler_states == 15, s.quaternion_states == 16, s.inputs == 3]),
            "model",
            data,
        ),
        Claim(
            "relative-degree-structure",
            "Sec. 2.1.3",
            "From motor torque, position has relative degree 3 (torque, rotor speed, thrust, "
            "acceleration) and attitude relative degree 2.",
            f"position {s.relative_degree_position}, attitude {s.relative_degree_attitude}",
            verdict_of(
                [s.relative_degree_position == (3, 3, 3), s.relative_degree_attitude == (2, 2, 2)]
            ),
            "model",
            data,
        ),
    ]


def reaction_claim(reaction: ReactionTorque) -> Claim:
    phys, paper = reaction.physical.max_ratio, reaction.paper.min_ratio
    conserved_by_eq2 = paper < 1e-9
    return Claim(
        "reaction-torque",
        "Eq. 2 vs Eq. 10",
        "The body moment carries the motor reaction -tau_i (Eq. 2) on top of the rotor-body "
        "coupling of the kinetic energy (Eq. 10), consistently: a free vehicle's angular "
        "momentum is then conserved.",
        f"free vehicle, {reaction.points} random states: |dH/dt| / |A tau| = {paper:.3f} with "
        f"Eq. 2's term (angular momentum not conserved), {phys:.1e} without it",
        "confirmed" if conserved_by_eq2 else "refuted",
        "model",
        asdict(reaction),
    )


def eq25_claim(eq25: Eq25Check) -> Claim:
    holds = eq25.max_rel_error < 1e-12 and eq25.max_psi_dependence < 1e-12
    return Claim(
        "eq25",
        "Eq. 24-25",
        "At a candidate equilibrium, psi enters x_ddot, y_ddot only through an invertible "
        "rotation (Eq. 25) and no other constraint, so psi is free.",
        f"Eq. 25 matches the model to {eq25.max_rel_error:.1e} (relative, "
        f"{eq25.points} random states); constraints change with psi by "
        f"{eq25.max_psi_dependence:.1e}",
        "confirmed" if holds else "refuted",
        "equilibria",
        asdict(eq25),
    )


def eq26_claim(reports: Mapping[str, AnalysisReport], balanced: ClosedForms) -> Claim:
    """Eq. 26 against the symbolic derivation in each reaction convention."""
    rows = {
        name: next(p for p in r.paper_comparison if p.equation == "Eq. 26 k")
        for name, r in reports.items()
    }
    parts = [
        f"{name}: " + ("agrees" if p.agrees else f"derived/paper = {p.ratio}")
        for name, p in rows.items()
    ]
    parts.append(
        f"balanced preset (true equilibrium): k = {balanced.k:.4g}, Eq. 26 gives "
        f"{balanced.paper_k:.4g}"
    )
    return Claim(
        "eq26",
        "Eq. 26",
        "A true (non-spinning) equilibrium exists under the condition k_p = 4 sqrt(3) d_p^2 / "
        "(l^2 m g).",
        "; ".join(parts),
        verdict_of([p.agrees for p in rows.values()]),
        "equilibria",
        {name: {"agrees": p.agrees, "ratio": str(p.ratio)} for name, p in rows.items()},
    )


def _omega(c: ClosedForms) -> tuple[float | None, float]:
    return c.numeric_omega, c.paper_omega


def _yaw_rate(c: ClosedForms) -> tuple[float | None, float]:
    return c.numeric_yaw_rate, c.paper_yaw_rate


def eq29_claims(
    reports: Mapping[str, AnalysisReport], closed: Mapping[str, ClosedForms]
) -> list[Claim]:
    """Eq. 29's Omega* and psi_dot*: symbolic comparison per convention and the numbers."""
    out = []
    for key, label, numbers in (
        ("Eq. 29 Omega*", "Omega*", _omega),
        ("Eq. 29 psi_dot*", "psi_dot*", _yaw_rate),
    ):
        holds, parts, data = [], [], {}
        for name, r in reports.items():
            p = next(c for c in r.paper_comparison if c.equation == key)
            numeric, paper = numbers(closed[name])
            if numeric is None:
                raise ValueError(f"{name}: closed forms without the numeric hover")
            numeric_agrees = _close(numeric, paper, 1e-6)
            holds.append(p.agrees and numeric_agrees)
            parts.append(
                f"{name}: found {numeric:.6g} rad/s, Eq. 29 gives {paper:.6g}"
                + ("" if p.agrees else f" (derived/paper = {p.ratio})")
            )
            data[name] = {
                "symbolic_agrees": p.agrees,
                "ratio": str(p.ratio),
                "numeric": numeric,
                "paper": paper,
            }
        out.append(
            Claim(
                f"eq29-{'omega' if label == 'Omega*' else 'yaw-rate'}",
                "Eq. 29",
                f"At the upright spinning hover, {label} = "
                + (
                    "sqrt(g m / (sqrt(3) k))."
                    if label == "Omega*"
                    else "-(3^(1/4) d_p sqrt(g k m) - 2 g k l m) / (2 d_r k)."
                ),
                "; ".join(parts),
                verdict_of(holds),
                "equilibria",
                data,
            )
        )
    return out


def theorem1_claim(verdicts: Mapping[str, StabilizabilityVerdict]) -> Claim:
    """Theorem 1 on every trirotor analysed: no LAS by continuous static feedback."""
    holds, parts = [], []
    for name, v in verdicts.items():
        holds.append(not v.necessary_condition_holds)
        E = v.equilibrium_set
        parts.append(
            f"{name}: "
            + (
                "no true equilibrium (only the spinning hover)"
                if E is None
                else f"dim E = {E.dimension} ({', '.join(E.directions)})"
            )
            + f" vs {v.n_inputs} inputs"
        )
    return Claim(
        "theorem1",
        "Theorem 1",
        "The trirotor cannot be made locally asymptotically stable by any continuous "
        "time-invariant state feedback with its 3 inputs.",
        "; ".join(parts),
        verdict_of(holds),
        "theorems",
        {name: _verdict_dict(v) for name, v in verdicts.items()},
    )


def _verdict_dict(v: StabilizabilityVerdict) -> dict[str, Any]:
    E = v.equilibrium_set
    return {
        "verdict": v.verdict,
        "reason": v.reason,
        "inputs": v.n_inputs,
        "dimension": None if E is None else E.dimension,
        "directions": [] if E is None else list(E.directions),
    }


def theorem2_claim(
    layouts: tuple[Theorem2Layout, ...], contrast: Mapping[str, StabilizabilityVerdict]
) -> Claim:
    dims = [row.dimension for row in layouts]
    holds = [
        row.equilibrium
        and not row.necessary_condition_holds
        and row.dimension is not None
        and row.dimension >= 4
        for row in layouts
    ]
    contrast_text = "; ".join(
        f"contrast {name} ({v.n_inputs} inputs): dim E = "
        f"{v.equilibrium_set.dimension if v.equilibrium_set else '-'}, {v.verdict}"
        for name, v in contrast.items()
    )
    return Claim(
        "theorem2",
        "Theorem 2",
        "No 3-input rigid-body UAV can be made LAS by continuous time-invariant state feedback: "
        "its equilibrium set always contains x, y, z and psi.",
        f"{len(layouts)} random 3-rotor layouts with an equilibrium: dim E = "
        f"{sorted(set(dims))} > 3 inputs in {sum(holds)}/{len(layouts)}; {contrast_text}",
        verdict_of(holds),
        "theorems",
        {
            "layouts": [asdict(row) for row in layouts],
            "contrast": {k: _verdict_dict(v) for k, v in contrast.items()},
        },
    )


def eq30_claim(reports: Mapping[str, AnalysisReport]) -> Claim:
    holds, parts = [], []
    for name, r in reports.items():
        c = r.controllability
        holds.append(c is not None and c.kalman_rank == 14 and c.pbh_rank == 14)
        parts.append(
            f"{name}: Kalman rank {c.kalman_rank} (smallest singular value "
            f"{c.kalman_singular_values[-1]:.2e}), PBH rank {c.pbh_rank}"
            if c is not None
            else f"{name}: no relative equilibrium"
        )
    return Claim(
        "eq30",
        "Eq. 30",
        "The psi-free model (14 states) linearized at the upright spinning hover is "
        "controllable: rank C(A, B) = 14.",
        "; ".join(parts),
        verdict_of(holds),
        "controllability",
        {name: r.to_dict()["controllability"] for name, r in reports.items()},
    )


def zero_dynamics_claim(reports: Mapping[str, AnalysisReport], stable: ZeroDynamics) -> Claim:
    """Relative degree (3, 3, 3) and dim 6 per convention; the stability found on the way."""
    holds, parts = [], []
    for name, r in reports.items():
        z = r.zero_dynamics
        holds.append(r.relative_degree == (3, 3, 3) and z is not None and z.dimension == 6)
        parts.append(
            f"{name}: relative degree {r.relative_degree}, dim "
            f"{None if z is None else z.dimension}" + ("" if z is None else f", {_stability(z)}")
        )
    parts.append(f"stable preset: dim {stable.dimension}, {_stability(stable)}")
    return Claim(
        "zero-dynamics",
        "Eq. 31-42",
        "The position output has vector relative degree (3, 3, 3); output zeroing leaves "
        "6-dimensional zero dynamics (the attitude).",
        "; ".join(parts),
        verdict_of(holds),
        "zero-dynamics",
        {
            **{name: r.to_dict()["zero_dynamics"] for name, r in reports.items()},
            "stable preset": {
                "dimension": stable.dimension,
                "max_real_part": stable.max_real_part,
                "stable": stable.stable,
            },
        },
    )


def _stability(z: ZeroDynamics) -> str:
    return f"{'stable' if z.stable else 'unstable'} (max Re {z.max_real_part:+.3g} 1/s)"
