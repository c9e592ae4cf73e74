"""The claims decided by closed-loop runs: h1 and h2 basins, h3's circle, and what flies.

Same rules as :mod:`trirotor.reproduce.claims`: each function takes typed evidence and returns a
:class:`~trirotor.reproduce.claims.Claim` whose verdict and text come from the same numbers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict

from trirotor.reproduce.claims import Claim, verdict_of
from trirotor.reproduce.evidence_types import (
    BasinSummary,
    FlightEvidence,
    FlightSummary,
    SpinAndOrbit,
)

__all__ = ["flies_claims", "h1_claim", "h2_claim", "h3_claim"]


def h1_claim(basins: Mapping[str, BasinSummary]) -> Claim:
    """h1: the final attitude depends on the initial state (rarely upright)."""
    holds, parts = [], []
    for name, b in basins.items():
        spread = b.final_tilt_deg_percentiles
        depends = (
            b.completed_fraction > 0
            and spread is not None
            and (spread[-1] - spread[0]) > b.upright_threshold_deg
        )
        holds.append(bool(depends and b.upright_fraction < 0.5))
        parts.append(_basin_text(name, b))
    return Claim(
        "h1-attitude",
        "Eq. 43, Sec. 4.2",
        "Under the set-point output h1 the attitude converges to an attitude that depends on the "
        "initial state, rarely the upright one.",
        "; ".join(parts),
        verdict_of(holds),
        "h1-h2",
        {name: asdict(b) for name, b in basins.items()},
    )


def h2_claim(basins: Mapping[str, BasinSummary], h1: Mapping[str, BasinSummary]) -> Claim:
    """h2: the spiral target makes the attitude converge upright (better than h1)."""
    holds, parts = [], []
    for name, b in basins.items():
        holds.append(
            b.upright_fraction >= 0.9 and b.upright_fraction > h1[name].upright_fraction - 1e-12
        )
        parts.append(_basin_text(name, b))
    return Claim(
        "h2-upright",
        "Eq. 44-45, Fig. 3-4",
        "With the spiral moving target h2 the attitude (zero dynamics) converges to the upright "
        "attitude.",
        "; ".join(parts),
        verdict_of(holds),
        "h1-h2",
        {name: asdict(b) for name, b in basins.items()},
    )


def _basin_text(name: str, b: BasinSummary) -> str:
    p = b.final_tilt_deg_percentiles
    return (
        f"{name}: {b.upright_fraction:.0%} of {b.runs} starts ({b.starts}; tilt up to "
        f"{b.max_initial_tilt_deg:.0f} deg) end upright (< {b.upright_threshold_deg:g} deg), "
        f"{b.completed_fraction:.0%} complete"
        + ("" if p is None else f", final tilt median {p[1]:.2g}, max {p[-1]:.2g} deg")
    )


def h3_claim(h3: SpinAndOrbit) -> Claim:
    tracked = h3.status == "completed" and h3.max_tracking_error < 1e-3
    unequal = abs(h3.spin_period - h3.orbit_period) > 0.01 * h3.orbit_period
    return Claim(
        "h3-circle",
        "Sec. 4.3, Fig. 5-6",
        "Under the circle output h3 the vehicle tracks the circle; its attitude does not settle "
        "and its spin period differs from the orbit period.",
        f"max tracking error {h3.max_tracking_error:.1e} m (second half); spin period "
        f"{h3.spin_period:.4g} s vs orbit period {h3.orbit_period:.4g} s; tilt varies by "
        f"{h3.tilt_range_deg:.3g} deg",
        "confirmed" if tracked and unequal else "refuted",
        "h3",
        asdict(h3),
    )


def flies_claims(flights: FlightEvidence) -> list[Claim]:
    """What flies on the paper's airframe instead (the toolkit's claims, same test)."""
    return [
        _flies_claim(
            "relaxed-hover",
            "The relaxed-hover LQR about the spinning hover stabilizes the paper's airframe and "
            "flies the paper's [0,0,0] -> [20,25,30] move.",
            flights.relaxed_hover.summary,
        ),
        _flies_claim(
            "stabilized-output-zeroing",
            "Output zeroing with a stabilizing LQR outer loop on the yaw-free states flies the "
            "same move on the same airframe.",
            flights.stabilized_output_zeroing.summary,
        ),
    ]


def _flies_claim(claim_id: str, statement: str, f: FlightSummary) -> Claim:
    holds = (
        f.closed_loop_stable
        and f.upright_fraction == 1.0
        and f.move_status == "completed"
        and f.move_final_error < 1e-3
    )
    return Claim(
        claim_id,
        "toolkit (docs/control.md)",
        statement,
        f"closed-loop max Re {f.closed_loop_max_real:+.3g} 1/s; "
        f"{f.upright_fraction:.0%} of {f.runs} perturbed starts recover (< "
        f"{f.upright_threshold_deg:g} deg); move: {f.move_status}, final error "
        f"{f.move_final_error:.1e} m, max tilt {f.move_max_tilt_deg:.3g} deg",
        "confirmed" if holds else "refuted",
        "flies",
        asdict(f),
    )
