"""Claims from typed evidence: verdicts, text and the JSON of a row, without running anything."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import xarray as xr

from trirotor.reproduce import claims, flight_claims
from trirotor.reproduce.evidence_types import (
    Basin,
    BasinEvidence,
    BasinMap,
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


def _basin_map(final: np.ndarray, status: np.ndarray) -> BasinMap:
    """A 2 x 2 roll x pitch basin map, as a sweep's store holds it."""
    dims = ("roll_deg", "pitch_deg")
    outcome = np.where(status == 0, np.where(final < 2.0, 0, 1), 2)
    grid = xr.Dataset(
        {
            "status": (dims, status),
            "outcome": (dims, outcome),
            "initial_tilt_deg": (dims, np.array([[10.0, 50.0], [30.0, 62.0]])),
            "final_tilt_deg": (dims, final),
        },
        coords={"roll_deg": [-45.0, 45.0], "pitch_deg": [-45.0, 45.0]},
    )
    return BasinMap("s", grid, 2.0)


def test_basin_summary_and_h1_h2_claims():
    done = np.zeros((2, 2), dtype=np.int8)
    basins = BasinEvidence(
        h1={"stable": _basin_map(np.array([[1.0, 40.0], [20.0, 30.0]]), done)},
        h2={"stable": _basin_map(np.array([[0.5, 1.0], [1.5, 0.2]]), done)},
    )
    assert [label for label, _ in basins.labelled()] == ["h1, stable preset", "h2, stable preset"]
    h1 = {k: b.summary() for k, b in basins.h1.items()}
    h2 = {k: b.summary() for k, b in basins.h2.items()}
    assert h1["stable"].final_tilt_deg_percentiles == pytest.approx((1.0, 25.0, 37.0, 40.0))
    assert h1["stable"].upright_fraction == 0.25 and h1["stable"].max_initial_tilt_deg == 62.0
    assert flight_claims.h1_claim(h1).verdict == "confirmed"
    assert flight_claims.h2_claim(h2, h1).verdict == "confirmed"
    claim = flight_claims.h2_claim(h2, h1)
    assert (
        "100% of 4 starts (2 x 2 roll x pitch grid, +-45 deg; tilt up to 62 deg)" in claim.computed
    )
    data = _json(claim)["data"]["stable"]
    assert data["upright_fraction"] == 1.0 and data["runs"] == 4
    stopped = _basin_map(np.full((2, 2), np.nan), np.full((2, 2), 3, dtype=np.int8)).summary()
    assert stopped.final_tilt_deg_percentiles is None
    assert "0% complete" in flight_claims.h1_claim({"paper": stopped}).computed


def test_random_starts_are_summarised_as_such():
    """The flights' perturbed starts are random: the summary says so."""
    b = Basin("s", np.array([10.0, 5.0]), np.array([0.5, np.nan]), ["completed", "event"], 2.0)
    s = b.summary()
    assert (s.starts, s.runs, s.upright_fraction, s.completed_fraction) == ("random", 2, 0.5, 0.5)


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
