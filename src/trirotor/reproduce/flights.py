"""The reproduction's closed-loop steps: the paper's scenarios, the hover-stabilizing flights
and the basin maps, flown on the numba kernels (each step waits only for the kernel it flies
with, :class:`~trirotor.simulation.fast.WarmingUp`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from trirotor.reproduce import evidence
from trirotor.reproduce.budget import BACKEND, Budget
from trirotor.reproduce.evidence_types import (
    BasinEvidence,
    BasinMap,
    Flight,
    FlightEvidence,
    FlightSummary,
    ScenarioRuns,
    SpinAndOrbit,
)
from trirotor.scenarios import Scenario, load_scenario
from trirotor.simulation.fast import WarmingUp

__all__ = ["basin_evidence", "flight_evidence", "scenario_runs"]


def _scenario(name: str, budget: Budget, **overrides: Any) -> Scenario:
    """The scenario ``name`` within the budget's duration (a target switch at its middle)."""
    sc = load_scenario(name)
    if budget.scenario_duration is not None:
        overrides.setdefault("duration", min(budget.scenario_duration, sc.data["duration"]))
        if "switch" in sc.data["reference"]:
            overrides.setdefault("reference.switch.time", 0.5 * overrides["duration"])
    return sc.with_overrides(overrides) if overrides else sc


def _flight(kind: str, budget: Budget, upright_deg: float = 1.0) -> Flight:
    """A hover-stabilizing design on the paper preset: perturbed starts, then the paper's move.

    The perturbed starts use the move's controller before its target switch (one design)."""
    name = "relaxed-hover-move" if kind == "relaxed_hover" else "stabilized-oz-move"
    move = _scenario(name, budget)
    setup = move.setup()
    before_switch = float(move.data["reference"]["switch"]["time"])
    recovery = move.with_overrides({"duration": min(before_switch, 20.0)})
    recovered, _ = evidence.basin(
        recovery,
        budget.recovery_runs,
        max_tilt_deg=20.0,
        upright_deg=upright_deg,
        seed=1,
        backend=BACKEND,
        setup=setup,
    )
    traj = move.run(backend=BACKEND, setup=setup)
    d = recovered.summary()
    summary = FlightSummary(
        closed_loop_stable=setup.design.stable,
        closed_loop_max_real=float(setup.design.closed_loop_eigenvalues.real.max()),
        runs=d.runs,
        upright_fraction=d.upright_fraction,
        upright_threshold_deg=upright_deg,
        move_status=traj.status,
        move_final_error=float(np.linalg.norm(traj.position[-1] - traj.reference[-1])),
        move_max_tilt_deg=float(evidence.tilt_deg(traj.x, setup.hover).max()),
    )
    return Flight(summary, traj)


def scenario_runs(budget: Budget, compiling: WarmingUp) -> tuple[ScenarioRuns, SpinAndOrbit]:
    names = ("h1-setpoint", "h1-paper-airframe", "h2-spiral", "h3-circle")
    scenarios = {name: _scenario(name, budget) for name in names}
    setups = {name: sc.setup() for name, sc in scenarios.items()}  # JAX, beside numba's compile
    compiling.wait_for("simulate_runs")  # numba's compile in a second process (warming_up)
    run = {name: scenarios[name].run(backend=BACKEND, setup=setups[name]) for name in names}
    runs = ScenarioRuns(
        h1_setpoint=run["h1-setpoint"],
        h1_paper_airframe=run["h1-paper-airframe"],
        h2_spiral=run["h2-spiral"],
        h3_circle=run["h3-circle"],
    )
    h3 = load_scenario("h3-circle").data["reference"]
    return runs, evidence.spin_and_orbit(runs.h3_circle, float(h3["frequency"]))


def flight_evidence(budget: Budget) -> FlightEvidence:
    """Relaxed hover and stabilized output zeroing: each a move and a batch of perturbed starts
    (an adaptive batch, on the kernel :func:`scenario_runs` waited for)."""
    return FlightEvidence(
        relaxed_hover=_flight("relaxed_hover", budget),
        stabilized_output_zeroing=_flight("stabilized_output_zeroing", budget),
    )


_BASINS = (
    ("h1", "h1-setpoint", "stable"),
    ("h2", "h2-spiral", "stable"),
    ("h1", "h1-setpoint", "paper"),
    ("h2", "h2-spiral", "paper"),
)


def basin_evidence(budget: Budget, data: Path, compiling: WarmingUp) -> BasinEvidence:
    """The roll x pitch basin maps, each a sweep whose store is data/basin-OUTPUT-AIRFRAME.zarr."""
    compiling.wait_for("simulate_lanes")  # fixed-step sweeps
    out: dict[str, dict[str, BasinMap]] = {"h1": {}, "h2": {}}
    for output, name, airframe in _BASINS:
        overrides: dict[str, Any] = {
            "airframe": airframe,
            "duration": budget.basin_duration,
            "saveat": 101,
        }
        if "switch" in load_scenario(name).data["reference"]:
            overrides["reference.switch.time"] = 1e9  # the basin is about the first target
        out[output][airframe] = evidence.basin_map(
            name,
            data / f"basin-{output}-{airframe}.zarr",
            points=budget.basin_points,
            half_width_deg=budget.basin_half_width_deg,
            overrides=overrides,
        )
    return BasinEvidence(h1=out["h1"], h2=out["h2"])
