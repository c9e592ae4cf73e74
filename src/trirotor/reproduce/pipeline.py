"""`reproduce`: every analysis and scenario of the paper, into one report folder.

The steps run in order, each named on a rich progress bar. Everything is written into a
temporary sibling folder that replaces ``out`` only when the whole run has succeeded, so an
interrupted run leaves the previous report (or nothing) behind, never half a report.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from trirotor.analysis.equilibria import find_relative_equilibrium
from trirotor.analysis.report import analyze
from trirotor.analysis.stabilizability import stabilizability
from trirotor.analysis.zero_dynamics import zero_dynamics, zero_dynamics_map
from trirotor.files import check_output_folder, replace_folder, temporary_folder
from trirotor.jax_cache import cache_settings, call_with_cache_settings
from trirotor.model.airframe import Airframe, preset
from trirotor.model.dynamics import EulerModel
from trirotor.processes import Offloaded, offloaded
from trirotor.reproduce import claims, evidence, flight_claims
from trirotor.reproduce.evidence_types import (
    Analyses,
    BasinEvidence,
    BasinMap,
    EquilibriaEvidence,
    Evidence,
    FailureTable,
    Flight,
    FlightEvidence,
    FlightSummary,
    ModelEvidence,
    ScenarioRuns,
    SpinAndOrbit,
    TheoremEvidence,
    ZeroDynamicsEvidence,
)
from trirotor.reproduce.failures import analyze_cases, failure_cases, failure_tables
from trirotor.reproduce.figures import draw_scenarios, write_figures
from trirotor.reproduce.render import render_html, render_markdown
from trirotor.scenarios import load_scenario
from trirotor.simulation.fast import WarmingUp, warming_up

__all__ = ["Budget", "Reproduction", "reproduce"]


@dataclass(frozen=True)
class Budget:
    """How much is run: the full reproduction or the quick one used by the tests (whose
    rotor-failure tables hold the single failures only, ``failure_set_size`` 1)."""

    basin_points: int
    """The basin maps' roll x pitch grid: basin_points x basin_points starts."""
    basin_half_width_deg: float
    basin_duration: float
    recovery_runs: int
    theorem2_layouts: int
    scenario_duration: float | None
    """None: each scenario's own duration."""
    map_points: int
    movie_seconds: float
    failure_set_size: int  # the rotor-failure tables' largest set (3: singles, pairs, triples)


FULL = Budget(
    basin_points=32,
    basin_half_width_deg=45.0,
    basin_duration=40.0,
    recovery_runs=20,
    theorem2_layouts=10,
    scenario_duration=None,
    map_points=12,
    movie_seconds=10.0,
    failure_set_size=3,
)
QUICK = Budget(
    basin_points=4,
    basin_half_width_deg=45.0,
    basin_duration=6.0,
    recovery_runs=3,
    theorem2_layouts=2,
    scenario_duration=4.0,
    map_points=4,
    movie_seconds=2.0,
    failure_set_size=1,  # single failures only
)

BACKEND = "numba"
"""Every closed-loop run: the compiled kernels, which the tests hold to the diffrax simulator."""


@dataclass(frozen=True)
class Reproduction:
    """What a run produced: the claims and where the files are."""

    out: Path
    claims: list[claims.Claim]
    files: list[Path]
    seconds: float


class _Steps:
    """A rich progress bar over named steps (silent when ``show`` is False)."""

    def __init__(self, names: list[str], show: bool):
        self.progress = Progress(
            TextColumn("{task.description:<44}"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total}"),
            TimeElapsedColumn(),
            disable=not show,
        )
        self.task = self.progress.add_task("reproduce", total=len(names))

    def __enter__(self) -> _Steps:
        self.progress.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.__exit__(*exc)

    def run(self, name: str, fn: Callable[[], Any]) -> Any:
        self.progress.update(self.task, description=name)
        result = fn()
        self.progress.advance(self.task)
        return result


def _scenario(name: str, budget: Budget, **overrides: Any):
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


def _write_json(path: Path, data: Any) -> Path:
    path.write_text(json.dumps(data, indent=2, default=_jsonable) + "\n", encoding="utf-8")
    return path


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray | np.generic):  # a scalar's tolist() is its item()
        return value.tolist()
    if isinstance(value, complex):
        return [value.real, value.imag]
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


STEPS = (
    "analysis: paper preset, both reaction conventions",
    "model structure, reaction torque, Eq. 25",
    "Theorems 1-2: balanced, random layouts, quadrotor",
    "zero dynamics: stable preset and parameter map",
    "scenarios: h1, h2, h3 (output zeroing)",
    "what flies: relaxed hover, stabilized output zeroing",
    "basins: h1 vs h2 over initial attitudes",
    "rotor failure: paper, quadrotor, hexarotor",
    "figures and movie",
    "report",
)


def reproduce(
    out: str | os.PathLike[str] = "trirotor-report", *, quick: bool = False, progress: bool = True
) -> Reproduction:
    """Reproduce the paper into ``out``: report.html, report.md, analysis.json, figures/ (PNG and
    SVG), data/ (NetCDF trajectories, the basin maps' Zarr stores) and movie.mp4. ``quick`` runs
    a small budget (tests)."""
    budget = QUICK if quick else FULL
    out = check_output_folder(out)  # before the work, not after it
    start = time.perf_counter()
    with temporary_folder(out) as work:
        table, files = _run(work, budget, progress)
        replace_folder(work, out)
    files = [out / p.relative_to(work) for p in files]
    return Reproduction(out, table, files, time.perf_counter() - start)


_BASINS = (
    ("h1", "h1-setpoint", "stable"),
    ("h2", "h2-spiral", "stable"),
    ("h1", "h1-setpoint", "paper"),
    ("h2", "h2-spiral", "paper"),
)


def _basins(budget: Budget, data: Path, compiling: WarmingUp) -> BasinEvidence:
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


def _model_and_equilibria(
    paper: Airframe, analyses: Analyses
) -> tuple[ModelEvidence, EquilibriaEvidence]:
    model = ModelEvidence(
        structure=evidence.model_structure(paper, analyses.physical.relative_equilibrium),
        reaction=evidence.reaction_torque(paper),
    )
    equilibria = EquilibriaEvidence(
        eq25=evidence.eq25_horizontal_acceleration(paper),
        balanced=evidence.paper_closed_forms(preset("balanced")),
        closed_forms={
            name: evidence.paper_closed_forms(rep.airframe, rep.relative_equilibrium)
            for name, rep in analyses.by_name().items()
        },
    )
    return model, equilibria


def _theorems(analyses: Analyses, budget: Budget) -> TheoremEvidence:
    return TheoremEvidence(
        paper=analyses.physical.verdict,
        balanced=stabilizability(EulerModel(preset("balanced"))),
        layouts=evidence.theorem2_random_layouts(budget.theorem2_layouts),
        quadrotor=stabilizability(EulerModel(preset("quadrotor"))),
    )


def _zero_dynamics(paper: Airframe, stable: Airframe, budget: Budget) -> ZeroDynamicsEvidence:
    n = budget.map_points
    stable_model = EulerModel(stable)
    return ZeroDynamicsEvidence(
        stable=zero_dynamics(stable_model, find_relative_equilibrium(stable_model)),
        map=zero_dynamics_map(
            EulerModel(paper),
            ("d_r", np.geomspace(1e-4, 1e-1, n)),
            ("j", np.geomspace(1e-4, 5e-3, n)),
        ),
    )


def _scenarios(budget: Budget, compiling: WarmingUp) -> tuple[ScenarioRuns, SpinAndOrbit]:
    names = ("h1-setpoint", "h1-paper-airframe", "h2-spiral", "h3-circle")
    scenarios = {name: _scenario(name, budget) for name in names}
    setups = {name: sc.setup() for name, sc in scenarios.items()}  # JAX, beside numba's compile
    compiling.wait_for("simulate_one")  # numba's compile in a second process (warming_up)
    run = {name: scenarios[name].run(backend=BACKEND, setup=setups[name]) for name in names}
    runs = ScenarioRuns(
        h1_setpoint=run["h1-setpoint"],
        h1_paper_airframe=run["h1-paper-airframe"],
        h2_spiral=run["h2-spiral"],
        h3_circle=run["h3-circle"],
    )
    h3 = load_scenario("h3-circle").data["reference"]
    return runs, evidence.spin_and_orbit(runs.h3_circle, float(h3["frequency"]))


def _flights(budget: Budget, compiling: WarmingUp) -> FlightEvidence:
    compiling.wait_for("simulate_batch")  # the perturbed starts: an adaptive batch
    return FlightEvidence(
        relaxed_hover=_flight("relaxed_hover", budget),
        stabilized_output_zeroing=_flight("stabilized_output_zeroing", budget),
    )


def _claims(ev: Evidence) -> list[claims.Claim]:
    reports = ev.analyses.by_name()
    h1 = {name: b.summary() for name, b in ev.basins.h1.items()}
    h2 = {name: b.summary() for name, b in ev.basins.h2.items()}
    return [
        *claims.model_claims(ev.model.structure),
        claims.reaction_claim(ev.model.reaction),
        claims.eq25_claim(ev.equilibria.eq25),
        claims.eq26_claim(reports, ev.equilibria.balanced),
        *claims.eq29_claims(reports, ev.equilibria.closed_forms),
        claims.theorem1_claim(ev.theorems.verdicts),
        claims.theorem2_claim(ev.theorems.layouts, {"quadrotor": ev.theorems.quadrotor}),
        claims.eq30_claim(reports),
        claims.zero_dynamics_claim(reports, ev.zero_dynamics.stable),
        flight_claims.h1_claim(h1),
        flight_claims.h2_claim(h2, h1),
        flight_claims.h3_claim(ev.h3),
        *flight_claims.flies_claims(ev.flights),
    ]


SECOND_PROCESS_NICENESS = 10
"""The second processes yield the cores to the others: when the kernels compile cold, their
process is on the critical path; when they load from the cache, a core is idle."""


FAILURE_PROCESSES = 2
"""The failure cases are dealt in turn to this many processes: in a warm full run the tables
(62 hover searches, about 55 s in one process) outlast every other step together."""


def _failure_tables(budget: Budget, failing: list[Offloaded]) -> tuple[FailureTable, ...]:
    """The tables from the cases' analyses, case k from ``failing[k % n]``."""
    parts = [job.result() for job in failing]
    n, m = sum(map(len, parts)), len(parts)
    return failure_tables(budget.failure_set_size, [parts[k % m][k // m] for k in range(n)])


def _run(work: Path, budget: Budget, show: bool) -> tuple[list[claims.Claim], list[Path]]:
    figures, data = work / "figures", work / "data"
    figures.mkdir()
    data.mkdir()
    paper, stable = preset("paper"), preset("stable")
    with contextlib.ExitStack() as stack:
        # three processes: this one, the numba warm-up, and one for the failure tables, which
        # are JAX alone and need nothing of the other steps
        compiling = stack.enter_context(warming_up("paper"))
        cases = failure_cases(budget.failure_set_size)
        failing = [
            stack.enter_context(
                offloaded(
                    call_with_cache_settings,
                    cache_settings(),
                    analyze_cases,
                    cases[k::FAILURE_PROCESSES],
                    nice=SECOND_PROCESS_NICENESS,
                )
            )
            for k in range(FAILURE_PROCESSES)
        ]
        steps = stack.enter_context(_Steps(list(STEPS), show))
        analyses = steps.run(
            STEPS[0],
            lambda: Analyses(
                physical=analyze(EulerModel(paper, reaction="physical")),
                paper_reaction=analyze(EulerModel(paper, reaction="paper")),
            ),
        )
        model, equilibria = steps.run(STEPS[1], lambda: _model_and_equilibria(paper, analyses))
        theorems = steps.run(STEPS[2], lambda: _theorems(analyses, budget))
        zero = steps.run(STEPS[3], lambda: _zero_dynamics(paper, stable, budget))
        # the steps above are JAX alone: they run while the warm-up compiles the numba kernels
        # that the steps below fly with
        scenarios, h3_numbers = steps.run(STEPS[4], lambda: _scenarios(budget, compiling))
        drawing = stack.enter_context(
            offloaded(
                draw_scenarios,
                work,
                scenarios,
                stable,
                budget.movie_seconds,
                nice=SECOND_PROCESS_NICENESS,
            )
        )
        flights = steps.run(STEPS[5], lambda: _flights(budget, compiling))
        basins = steps.run(STEPS[6], lambda: _basins(budget, data, compiling))
        failure = steps.run(STEPS[7], lambda: _failure_tables(budget, failing))
        ev = Evidence(
            analyses=analyses,
            model=model,
            equilibria=equilibria,
            theorems=theorems,
            zero_dynamics=zero,
            scenarios=scenarios,
            h3=h3_numbers,
            basins=basins,
            flights=flights,
            failure=failure,
        )

        def draw() -> list[Path]:
            others = write_figures(figures, ev)
            scenario_figures, movie = drawing.result()
            return [*scenario_figures, *others, movie]

        files = steps.run(STEPS[8], draw)

        def report() -> list[claims.Claim]:
            runs = {
                **scenarios.by_name(),
                "relaxed-hover-move": flights.relaxed_hover.move,
                "stabilized-oz-move": flights.stabilized_output_zeroing.move,
            }
            files.extend(traj.save(data / f"{name}.nc") for name, traj in runs.items())
            files.extend(sorted(data.glob("basin-*.zarr")))  # the basin maps' sweep stores
            table = _claims(ev)
            label = "quick" if budget is QUICK else "full"
            analysis = {
                "budget": label,
                "claims": [c.to_dict() for c in table],
                "analyses": {k: rep.to_dict() for k, rep in ev.analyses.by_name().items()},
            }
            files.append(_write_json(work / "analysis.json", analysis))
            pngs = {p.stem for p in figures.glob("*.png")}
            files.append(render_markdown(work / "report.md", table, label, pngs, failure))
            files.append(render_html(work / "report.html", table, label, figures, runs, failure))
            return table

        table = steps.run(STEPS[9], report)
    return table, files
