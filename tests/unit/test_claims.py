"""Claims from typed evidence: verdicts, text and the JSON of a row, without running anything."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from trirotor.reproduce import claims, flight_claims
from trirotor.reproduce.evidence_types import (
    Basin,
    BasinEvidence,
    Eq25Check,
    Flight,
    FlightEvidence,
    FlightSummary,
    ModelStructure,
    MomentumRatio,
    ReactionTorque,
    SpinAndOrbit,
)


def _json(claim: claims.Claim) -> dict:
    return json.loads(json.dumps(claim.to_dict()))


def test_model_claims_read_attributes_and_write_the_record_as_data():
    s = ModelStructure(15, 16, 3, (3, 3, 3), (2, 2, 2))
    states, degrees = claims.model_claims(s)
    assert states.verdict == degrees.verdict == "confirmed"
    assert states.computed == "15 Euler states, 16 quaternion states, 3 inputs"
    assert degrees.computed == "position (3, 3, 3), attitude (2, 2, 2)"
    assert _json(degrees)["data"] == {
        "euler_states": 15,
        "quaternion_states": 16,
        "inputs": 3,
        "relative_degree_position": [3, 3, 3],
        "relative_degree_attitude": [2, 2, 2],
    }
    wrong = claims.model_claims(dataclasses.replace(s, relative_degree_attitude=(2, 2, 1)))
    assert wrong[1].verdict == "holds only for some parameters"


def test_reaction_and_eq25_claims():
    r = ReactionTorque(20, physical=MomentumRatio(3e-15, 1e-16), paper=MomentumRatio(1.0, 1.0))
    c = claims.reaction_claim(r)
    assert c.verdict == "refuted"
    assert _json(c)["data"] == {
        "points": 20,
        "physical": {"max_ratio": 3e-15, "min_ratio": 1e-16},
        "paper": {"max_ratio": 1.0, "min_ratio": 1.0},
    }
    assert claims.eq25_claim(Eq25Check(20, 1e-16, 2e-16)).verdict == "confirmed"
    assert claims.eq25_claim(Eq25Check(20, 1e-3, 2e-16)).verdict == "refuted"


def test_basin_summary_and_h1_h2_claims():
    def basin(final: list[float], status: list[str]) -> Basin:
        return Basin("s", np.array([10.0, 50.0, 30.0]), np.array(final), status, 2.0)

    done = ["completed"] * 3
    basins = BasinEvidence(
        h1={"stable": basin([1.0, 40.0, 20.0], done)},
        h2={"stable": basin([0.5, 1.0, 1.5], done)},
    )
    assert [label for label, _ in basins.labelled()] == ["h1, stable preset", "h2, stable preset"]
    h1 = {k: b.summary() for k, b in basins.h1.items()}
    h2 = {k: b.summary() for k, b in basins.h2.items()}
    assert h1["stable"].final_tilt_deg_percentiles == pytest.approx((1.0, 20.0, 36.0, 40.0))
    assert flight_claims.h1_claim(h1).verdict == "confirmed"
    assert flight_claims.h2_claim(h2, h1).verdict == "confirmed"
    data = _json(flight_claims.h2_claim(h2, h1))["data"]["stable"]
    assert data["upright_fraction"] == 1.0 and data["runs"] == 3
    stopped = basin([np.nan] * 3, ["event"] * 3).summary()
    assert stopped.final_tilt_deg_percentiles is None
    assert "0% complete" in flight_claims.h1_claim({"paper": stopped}).computed


def test_h3_and_flies_claims():
    h3 = SpinAndOrbit("completed", 1e-4, 5.0, 9.4, 0.67, 12.3)
    assert flight_claims.h3_claim(h3).verdict == "confirmed"
    assert flight_claims.h3_claim(dataclasses.replace(h3, spin_period=5.0)).verdict == "refuted"
    good = FlightSummary(True, -0.8, 3, 1.0, 1.0, "completed", 1e-4, 2.0)
    bad = dataclasses.replace(good, move_final_error=40.0)
    hover, oz = flight_claims.flies_claims(
        FlightEvidence(Flight(good, move=None), Flight(bad, move=None))  # type: ignore[arg-type]
    )
    assert (hover.id, hover.verdict) == ("relaxed-hover", "confirmed")
    assert (oz.id, oz.verdict) == ("stabilized-output-zeroing", "refuted")
    assert _json(oz)["data"] == dataclasses.asdict(bad)


def test_records_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        Eq25Check(20, 0.0, 0.0).points = 3  # type: ignore[misc]
