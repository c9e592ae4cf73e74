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
from trirotor.jax_cache import cache_settings, call_with_jax_settings
from trirotor.model.airframe import Airframe, preset
from trirotor.model.dynamics import EulerModel
from trirotor.processes import offloaded
from trirotor.reproduce import claims, evidence, flight_claims
from trirotor.reproduce.budget import FULL, QUICK, Budget
from trirotor.reproduce.evidence_types import (
    Analyses,
    EquilibriaEvidence,
    Evidence,
    ModelEvidence,
    TheoremEvidence,
    ZeroDynamicsEvidence,
)
from trirotor.reproduce.failures import (
    analyze_cases,
    dealt,
    failure_cases,
    failure_tables,
    gathered,
)
from trirotor.reproduce.figures import draw_scenarios, write_figures
from trirotor.reproduce.flights import basin_evidence, flight_evidence, scenario_runs
from trirotor.reproduce.render import render_html, render_markdown
from trirotor.simulation.fast import warming_up

__all__ = ["Budget", "Reproduction", "reproduce"]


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
    "figures and movie",
    "rotor failure: paper, quadrotor, hexarotor",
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
(61 failure analyses, about 55 s in one process) outlast every other step together."""

FAILURE_PROCESS_SETTINGS = {"jax_cpu_enable_async_dispatch": False}
"""The failure processes' JAX runs each computation in the calling thread: their work is tens of
thousands of small calls one after another (the hover searches), where handing each call to
another thread and waiting for it costs more CPU than it overlaps (docs/design.md)."""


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
                    call_with_jax_settings,
                    cache_settings() | FAILURE_PROCESS_SETTINGS,
                    analyze_cases,
                    part,
                    nice=SECOND_PROCESS_NICENESS,
                )
            )
            for part in dealt(cases, FAILURE_PROCESSES)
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
        scenarios, h3_numbers = steps.run(STEPS[4], lambda: scenario_runs(budget, compiling))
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
        flights = steps.run(STEPS[5], lambda: flight_evidence(budget))
        basins = steps.run(STEPS[6], lambda: basin_evidence(budget, data, compiling))

        def draw() -> list[Path]:  # while the failure processes run: no figure needs them
            others = write_figures(figures, flights, zero, theorems, analyses, basins)
            scenario_figures, movie = drawing.result()
            return [*scenario_figures, *others, movie]

        files = steps.run(STEPS[7], draw)
        failure = steps.run(
            STEPS[8],
            lambda: failure_tables(
                budget.failure_set_size, gathered([job.result() for job in failing])
            ),
        )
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
