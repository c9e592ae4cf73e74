"""Typed evidence: what :mod:`trirotor.reproduce.evidence` computes and the claims read.

One frozen dataclass per piece of evidence, grouped per report section, and :class:`Evidence`
that holds them all. Claims and figures read attributes, so a misspelt name fails at import or
type-check time, not at the end of a run. ``dataclasses.asdict`` of a record is the ``data`` of
its claim in analysis.json (tuples become JSON lists).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from trirotor.analysis.failure import FailureAnalysis
from trirotor.analysis.report import AnalysisReport
from trirotor.analysis.stabilizability import StabilizabilityVerdict
from trirotor.analysis.zero_dynamics import ZeroDynamics, ZeroDynamicsMap
from trirotor.trajectory import Trajectory

if TYPE_CHECKING:  # a basin map's grid; the failure processes import these types without it
    import xarray as xr

__all__ = [
    "Analyses",
    "Basin",
    "BasinEvidence",
    "BasinMap",
    "BasinSummary",
    "ClosedForms",
    "Eq25Check",
    "EquilibriaEvidence",
    "Evidence",
    "FailureTable",
    "Flight",
    "FlightEvidence",
    "FlightSummary",
    "ModelEvidence",
    "ModelStructure",
    "MomentumRatio",
    "ReactionTorque",
    "ScenarioRuns",
    "SpinAndOrbit",
    "Theorem2Layout",
    "TheoremEvidence",
    "ZeroDynamicsEvidence",
]


# -- the analyses ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Analyses:
    """:func:`trirotor.analysis.report.analyze` of the paper preset in both reaction conventions."""

    physical: AnalysisReport
    paper_reaction: AnalysisReport
    """With the paper's Eq. 2 reaction term."""

    def by_name(self) -> dict[str, AnalysisReport]:
        """By the convention's name in the report: "physical", "paper's Eq. 2"."""
        return {"physical": self.physical, "paper's Eq. 2": self.paper_reaction}


# -- model structure and the reaction torque -------------------------------------------------


@dataclass(frozen=True)
class ModelStructure:
    """State and input counts and the relative degrees from motor torque (paper Sec. 2.1.3)."""

    euler_states: int
    quaternion_states: int
    inputs: int
    relative_degree_position: tuple[int, ...]
    relative_degree_attitude: tuple[int, ...]


@dataclass(frozen=True)
class MomentumRatio:
    """Extremes of |dH/dt| / |A tau| over the random states, in one reaction convention."""

    max_ratio: float
    min_ratio: float


@dataclass(frozen=True)
class ReactionTorque:
    """The free-vehicle angular-momentum test of both reaction conventions (Eq. 2 vs Eq. 10)."""

    points: int
    physical: MomentumRatio
    paper: MomentumRatio


@dataclass(frozen=True)
class ModelEvidence:
    """Section "model": the model's structure and the reaction-torque test."""

    structure: ModelStructure
    reaction: ReactionTorque


# -- equilibria ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Eq25Check:
    """Paper Eq. 25 against the model, and the psi dependence of the other constraints."""

    points: int
    max_rel_error: float
    max_psi_dependence: float


@dataclass(frozen=True)
class ClosedForms:
    """Eq. 26 and Eq. 29 evaluated on a symmetric trirotor, next to the numeric hover."""

    paper_omega: float
    """Eq. 29 Omega* (rad/s)."""
    paper_yaw_rate: float
    """Eq. 29 psi_dot* (rad/s)."""
    paper_k: float
    """The thrust coefficient Eq. 26 asks for."""
    k: float
    """The airframe's thrust coefficient."""
    numeric_omega: float | None = None
    """Mean |rotor speed| at the relative equilibrium found numerically (None: not given)."""
    numeric_yaw_rate: float | None = None
    """Yaw rate of that relative equilibrium (None: not given)."""


@dataclass(frozen=True)
class EquilibriaEvidence:
    """Section "equilibria": Eq. 25, and the closed forms of Eq. 26 and Eq. 29."""

    eq25: Eq25Check
    balanced: ClosedForms
    """Eq. 26 on the balanced preset (a true equilibrium)."""
    closed_forms: Mapping[str, ClosedForms]
    """Eq. 29 on the paper preset, per reaction convention (keys of ``Analyses.by_name``)."""


# -- Theorems 1 and 2 ------------------------------------------------------------------------


@dataclass(frozen=True)
class Theorem2Layout:
    """Theorem 2 on one random 3-input rigid body with a true equilibrium."""

    seed: int
    equilibrium: bool
    dimension: int | None
    """dim E; None when no equilibrium was found."""
    directions: tuple[str, ...]
    inputs: int
    necessary_condition_holds: bool


@dataclass(frozen=True)
class TheoremEvidence:
    """Section "theorems": the stabilizability verdicts behind Theorems 1 and 2."""

    paper: StabilizabilityVerdict
    """Theorem 1 on the paper preset."""
    balanced: StabilizabilityVerdict
    """Theorem 1 on the balanced preset (a true equilibrium)."""
    layouts: tuple[Theorem2Layout, ...]
    quadrotor: StabilizabilityVerdict
    """The 4-input contrast to Theorem 2."""

    @property
    def verdicts(self) -> dict[str, StabilizabilityVerdict]:
        """Theorem 1's verdicts by preset name."""
        return {"paper": self.paper, "balanced": self.balanced}


# -- zero dynamics ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ZeroDynamicsEvidence:
    """Section "zero-dynamics" (beside the analyses): the stable preset and the parameter map."""

    stable: ZeroDynamics
    map: ZeroDynamicsMap
    """Over body drag and body inertia of the paper preset."""


# -- basins of h1 and h2 ---------------------------------------------------------------------


@dataclass(frozen=True)
class BasinSummary:
    """A basin in numbers; the percentiles are over the completed runs (None if none)."""

    scenario: str
    starts: str
    """How the initial attitudes were chosen (a roll x pitch grid, or random)."""
    runs: int
    upright_fraction: float
    completed_fraction: float
    upright_threshold_deg: float
    final_tilt_deg_percentiles: tuple[float, ...] | None
    """Percentiles 0, 50, 90, 100 of the final tilt (deg)."""
    max_initial_tilt_deg: float


@dataclass(frozen=True)
class Basin:
    """Final tilt from the upright hover attitude over random initial attitudes (the flights'
    perturbed starts)."""

    scenario: str
    initial_tilt_deg: np.ndarray
    final_tilt_deg: np.ndarray
    status: list[str]
    upright_deg: float

    @property
    def upright(self) -> np.ndarray:
        """Runs that completed and ended within ``upright_deg`` of the upright attitude."""
        done = np.array([s == "completed" for s in self.status])
        return done & (self.final_tilt_deg < self.upright_deg)

    def summary(self) -> BasinSummary:
        """The numbers of the claims table."""
        finite = self.final_tilt_deg[np.isfinite(self.final_tilt_deg)]
        return BasinSummary(
            scenario=self.scenario,
            starts="random",
            runs=len(self.status),
            upright_fraction=float(self.upright.mean()),
            completed_fraction=float(np.mean([s == "completed" for s in self.status])),
            upright_threshold_deg=self.upright_deg,
            final_tilt_deg_percentiles=(
                tuple(np.percentile(finite, [0, 50, 90, 100]).tolist()) if finite.size else None
            ),
            max_initial_tilt_deg=float(self.initial_tilt_deg.max()),
        )


@dataclass(frozen=True)
class BasinMap:
    """Outcome over a roll x pitch grid of initial attitudes about the hover: a sweep's store
    (:mod:`trirotor.sweeps`) with ``outcome``, ``status``, ``initial_tilt_deg`` and
    ``final_tilt_deg`` over ``roll_deg`` x ``pitch_deg``."""

    scenario: str
    grid: xr.Dataset
    upright_deg: float

    @property
    def upright(self) -> np.ndarray:
        """Runs that completed and ended within ``upright_deg`` of the upright attitude."""
        return self.grid["outcome"].values == 0

    def summary(self) -> BasinSummary:
        """The numbers of the claims table."""
        completed = self.grid["status"].values == 0
        final = self.grid["final_tilt_deg"].values[completed]
        shape = " x ".join(str(n) for n in self.grid["outcome"].shape)
        half = float(np.abs(self.grid["roll_deg"].values).max())
        return BasinSummary(
            scenario=self.scenario,
            starts=f"{shape} roll x pitch grid, +-{half:g} deg",
            runs=int(completed.size),
            upright_fraction=float(self.upright.mean()),
            completed_fraction=float(completed.mean()),
            upright_threshold_deg=self.upright_deg,
            final_tilt_deg_percentiles=(
                tuple(np.percentile(final, [0, 50, 90, 100]).tolist()) if final.size else None
            ),
            max_initial_tilt_deg=float(self.grid["initial_tilt_deg"].values.max()),
        )


@dataclass(frozen=True)
class BasinEvidence:
    """Section "h1-h2": the basin maps of h1 (set-point) and h2 (spiral), keyed by airframe
    preset."""

    h1: Mapping[str, BasinMap]
    h2: Mapping[str, BasinMap]

    def labelled(self) -> Iterator[tuple[str, BasinMap]]:
        """("h1, stable preset", basin), ...: per airframe, h1 then h2 (the order they ran)."""
        for airframe in self.h1:
            yield f"h1, {airframe} preset", self.h1[airframe]
            yield f"h2, {airframe} preset", self.h2[airframe]


# -- the scenarios --------------------------------------------------------------------------


@dataclass(frozen=True)
class ScenarioRuns:
    """The paper's scenarios as run (on the budget's duration)."""

    h1_setpoint: Trajectory
    h1_paper_airframe: Trajectory
    h2_spiral: Trajectory
    h3_circle: Trajectory

    def by_name(self) -> dict[str, Trajectory]:
        """By scenario name (h1-setpoint, ...): the names of the files in data/."""
        return {
            "h1-setpoint": self.h1_setpoint,
            "h1-paper-airframe": self.h1_paper_airframe,
            "h2-spiral": self.h2_spiral,
            "h3-circle": self.h3_circle,
        }


# -- h3, the circle --------------------------------------------------------------------------


@dataclass(frozen=True)
class SpinAndOrbit:
    """h3 (Sec. 4.3) over the last part of the run: tracking, spin and orbit."""

    status: str
    max_tracking_error: float
    orbit_period: float
    spin_rate: float
    spin_period: float
    tilt_range_deg: float


# -- what flies ------------------------------------------------------------------------------


@dataclass(frozen=True)
class FlightSummary:
    """A hover-stabilizing design: its closed loop, perturbed starts, and the paper's move."""

    closed_loop_stable: bool
    closed_loop_max_real: float
    runs: int
    upright_fraction: float
    upright_threshold_deg: float
    move_status: str
    move_final_error: float
    move_max_tilt_deg: float


@dataclass(frozen=True)
class Flight:
    """The numbers of one design and the trajectory of its move."""

    summary: FlightSummary
    move: Trajectory


@dataclass(frozen=True)
class FlightEvidence:
    """Section "flies": the designs that fly the paper's airframe."""

    relaxed_hover: Flight
    stabilized_output_zeroing: Flight


# -- rotor failure ---------------------------------------------------------------------------


@dataclass(frozen=True)
class FailureTable:
    """What flight remains for each failure set of one airframe (failed rotors stopped)."""

    airframe: str
    """The preset's name."""
    analyses: tuple[FailureAnalysis, ...]
    """:func:`trirotor.analysis.failure.analyze_failure` of each set, in ``failure_sets`` order."""


# -- everything ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Evidence:
    """Everything a reproduction computed: claims, figures and analysis.json read from here."""

    analyses: Analyses
    model: ModelEvidence
    equilibria: EquilibriaEvidence
    theorems: TheoremEvidence
    zero_dynamics: ZeroDynamicsEvidence
    scenarios: ScenarioRuns
    h3: SpinAndOrbit
    basins: BasinEvidence
    flights: FlightEvidence
    failure: tuple[FailureTable, ...]
    """Section "failure": the paper preset, the quadrotor and the hexarotor."""
