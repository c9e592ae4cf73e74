"""`reproduce`: every analysis and scenario of the paper, into one report folder.

The steps run in order, each named on a rich progress bar. Everything is written into a
temporary sibling folder that replaces ``out`` only when the whole run has succeeded, so an
interrupted run leaves the previous report (or nothing) behind, never half a report.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from trirotor.analysis.equilibria import find_relative_equilibrium
from trirotor.analysis.report import analyze
from trirotor.analysis.stabilizability import stabilizability
from trirotor.analysis.zero_dynamics import zero_dynamics, zero_dynamics_map
from trirotor.model.airframe import preset
from trirotor.reproduce import claims, evidence
from trirotor.reproduce.render import render_html, render_markdown
from trirotor.scenarios import load_scenario
from trirotor.trajectory import Trajectory
from trirotor.viz import plots
from trirotor.viz.animation import animate

__all__ = ["Budget", "Reproduction", "reproduce"]


@dataclass(frozen=True)
class Budget:
    """How much is run: the full reproduction or the quick one used by the tests."""

    basin_runs: int
    basin_tilt_deg: float
    basin_duration: float
    recovery_runs: int
    theorem2_layouts: int
    scenario_duration: float | None
    """None: each scenario's own duration."""
    map_points: int
    movie_seconds: float


FULL = Budget(
    basin_runs=100,
    basin_tilt_deg=60.0,
    basin_duration=40.0,
    recovery_runs=20,
    theorem2_layouts=10,
    scenario_duration=None,
    map_points=12,
    movie_seconds=10.0,
)
QUICK = Budget(
    basin_runs=6,
    basin_tilt_deg=60.0,
    basin_duration=6.0,
    recovery_runs=3,
    theorem2_layouts=2,
    scenario_duration=4.0,
    map_points=4,
    movie_seconds=2.0,
)

FIGURE_DPI = 90
BACKEND = "numba"
"""Every closed-loop run goes through the compiled kernels (:mod:`trirotor.simulation.fast`); the
tests
check them against the diffrax reference simulator."""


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


def _flight(
    kind: str, budget: Budget, upright_deg: float = 1.0
) -> tuple[dict[str, Any], Trajectory]:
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
    d = recovered.to_dict()
    return (
        {
            "closed_loop_stable": setup.design.stable,
            "closed_loop_max_real": float(setup.design.closed_loop_eigenvalues.real.max()),
            "runs": d["runs"],
            "upright_fraction": d["upright_fraction"],
            "upright_threshold_deg": upright_deg,
            "move_status": traj.status,
            "move_final_error": float(np.linalg.norm(traj.position[-1] - traj.reference[-1])),
            "move_max_tilt_deg": float(evidence.tilt_deg(traj.x, setup.hover).max()),
        },
        traj,
    )


def _basin_figure(basins: dict[str, evidence.Basin]) -> Figure:
    """Final tilt against initial tilt for every run of the h1 / h2 basin comparison."""
    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.add_subplot()
    for (label, b), marker in zip(basins.items(), "os^v", strict=False):
        done = np.isfinite(b.final_tilt_deg)
        ax.scatter(
            b.initial_tilt_deg[done],
            np.maximum(b.final_tilt_deg[done], 1e-6),
            marker=marker,
            label=f"{label}: {b.upright.mean():.0%} upright",
        )
        if (~done).any():
            ax.scatter(
                b.initial_tilt_deg[~done],
                np.full((~done).sum(), 180.0),
                marker="x",
                label=f"{label}: stopped early ({(~done).sum()})",
            )
    ax.axhline(next(iter(basins.values())).upright_deg, color="crimson", ls="--", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("initial tilt from the upright hover attitude (deg)")
    ax.set_ylabel("final tilt (deg); x: run stopped early")
    ax.set_title("Basin comparison of h1 (set-point) and h2 (spiral) over initial attitudes")
    ax.legend(fontsize=8)
    return fig


def _write_json(path: Path, data: Any) -> Path:
    path.write_text(json.dumps(data, indent=2, default=_jsonable) + "\n", encoding="utf-8")
    return path


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, complex):
        return [value.real, value.imag]
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


def _save_figure(fig: Figure, folder: Path, name: str) -> list[Path]:
    paths = [folder / f"{name}.png", folder / f"{name}.svg"]
    for p in paths:
        fig.savefig(p, dpi=FIGURE_DPI)
    return paths


STEPS = (
    "analysis: paper preset, both reaction conventions",
    "model structure, reaction torque, Eq. 25",
    "Theorems 1-2: balanced, random layouts, quadrotor",
    "zero dynamics: stable preset and parameter map",
    "scenarios: h1, h2, h3 (output zeroing)",
    "basins: h1 vs h2 over initial attitudes",
    "what flies: relaxed hover, stabilized output zeroing",
    "figures",
    "movie",
    "report",
)


def reproduce(
    out: str | os.PathLike[str] = "trirotor-report", *, quick: bool = False, progress: bool = True
) -> Reproduction:
    """Reproduce the paper into ``out``: report.html, report.md, analysis.json, figures/ (PNG and
    SVG), data/ (NetCDF trajectories) and movie.mp4. ``quick`` runs a small budget (tests)."""
    budget = QUICK if quick else FULL
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    work = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}."))
    try:
        table, files = _run(work, budget, progress)
        if out.exists():
            shutil.rmtree(out)
        os.replace(work, out)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    files = [out / p.relative_to(work) for p in files]
    return Reproduction(out, table, files, time.perf_counter() - start)


_BASINS = (
    ("h1", "h1-setpoint", "stable"),
    ("h2", "h2-spiral", "stable"),
    ("h1", "h1-setpoint", "paper"),
    ("h2", "h2-spiral", "paper"),
)


def _basins(budget: Budget) -> dict[tuple[str, str], evidence.Basin]:
    out = {}
    for output, name, airframe in _BASINS:
        overrides: dict[str, Any] = {
            "airframe": airframe,
            "duration": budget.basin_duration,
            "saveat": 101,
        }
        if "switch" in load_scenario(name).data["reference"]:
            overrides["reference.switch.time"] = 1e9  # the basin is about the first target
        out[output, airframe], _ = evidence.basin(
            load_scenario(name).with_overrides(overrides),
            budget.basin_runs,
            max_tilt_deg=budget.basin_tilt_deg,
            backend=BACKEND,
        )
    return out


def _figures(folder: Path, r: dict[str, Any]) -> list[Path]:
    trajs, flights = r["trajectories"], r["flights"]
    files = []
    for name, make, traj in (
        ("fig3_spiral_3d", plots.fig3_trajectory_3d, trajs["h2-spiral"]),
        ("fig4_spiral", plots.fig4_time_histories, trajs["h2-spiral"]),
        ("fig5_circle", plots.fig5_circle_time_histories, trajs["h3-circle"]),
        ("fig6_circle_3d", plots.fig6_circle_3d, trajs["h3-circle"]),
        ("h1_paper_airframe", plots.fig4_time_histories, trajs["h1-paper-airframe"]),
        ("relaxed_hover_move", plots.fig4_time_histories, flights["relaxed_hover"][1]),
        ("relaxed_hover_move_3d", plots.fig3_trajectory_3d, flights["relaxed_hover"][1]),
        (
            "stabilized_oz_move",
            plots.fig4_time_histories,
            flights["stabilized_output_zeroing"][1],
        ),
    ):
        files += _save_figure(make(traj), folder, name)
    markers = {
        n: (float(af.body_drag[0, 0]), float(af.inertia[0, 0]))
        for n, af in ((n, preset(n)) for n in ("paper", "stable", "balanced"))
    }
    files += _save_figure(
        plots.zero_dynamics_map_figure(r["zero_dynamics_map"], markers), folder, "zero_dynamics_map"
    )
    files += _save_figure(
        plots.singular_values_figure(
            r["verdicts"]["balanced"].equilibrium_set, r["reports"]["physical"].controllability
        ),
        folder,
        "singular_values",
    )
    basins = {f"{o}, {a} preset": b for (o, a), b in r["basins"].items()}
    files += _save_figure(_basin_figure(basins), folder, "basins_h1_h2")
    return files


def _claims(r: dict[str, Any]) -> list[claims.Claim]:
    reports = r["reports"]
    basins = {key: b.to_dict() for key, b in r["basins"].items()}
    by_output = {o: {a: b for (out, a), b in basins.items() if out == o} for o in ("h1", "h2")}
    closed = {
        name: evidence.paper_closed_forms(rep.airframe, rep.relative_equilibrium)
        for name, rep in reports.items()
    }
    return [
        *claims.model_claims(r["structure"]),
        claims.reaction_claim(r["reaction"]),
        claims.eq25_claim(r["eq25"]),
        claims.eq26_claim(reports, evidence.paper_closed_forms(preset("balanced"))),
        *claims.eq29_claims(reports, closed),
        claims.theorem1_claim(r["verdicts"]),
        claims.theorem2_claim(r["layouts"], {"quadrotor": r["quadrotor"]}),
        claims.eq30_claim(reports),
        claims.zero_dynamics_claim(reports, r["zero_dynamics_stable"]),
        claims.h1_claim(by_output["h1"]),
        claims.h2_claim(by_output["h2"], by_output["h1"]),
        claims.h3_claim(r["h3"]),
        *claims.flies_claims({k: v[0] for k, v in r["flights"].items()}),
    ]


def _run(work: Path, budget: Budget, show: bool) -> tuple[list[claims.Claim], list[Path]]:
    figures, data = work / "figures", work / "data"
    figures.mkdir()
    data.mkdir()
    paper, stable = preset("paper"), preset("stable")
    r: dict[str, Any] = {}
    with _Steps(list(STEPS), show) as steps:
        r["reports"] = steps.run(
            STEPS[0],
            lambda: {
                "physical": analyze(paper, reaction="physical"),
                "paper's Eq. 2": analyze(paper, reaction="paper"),
            },
        )
        hover = r["reports"]["physical"].relative_equilibrium

        def structure() -> None:
            r["structure"] = evidence.model_structure(paper, hover)
            r["reaction"] = evidence.reaction_torque(paper)
            r["eq25"] = evidence.eq25_horizontal_acceleration(paper)

        steps.run(STEPS[1], structure)

        def theorems() -> None:
            r["verdicts"] = {
                "paper": r["reports"]["physical"].verdict,
                "balanced": stabilizability(preset("balanced")),
            }
            r["layouts"] = evidence.theorem2_random_layouts(budget.theorem2_layouts)
            r["quadrotor"] = stabilizability(preset("quadrotor"))

        steps.run(STEPS[2], theorems)

        def zero_dynamics_step() -> None:
            r["zero_dynamics_stable"] = zero_dynamics(stable, find_relative_equilibrium(stable))
            n = budget.map_points
            r["zero_dynamics_map"] = zero_dynamics_map(
                paper, ("d_r", np.geomspace(1e-4, 1e-1, n)), ("j", np.geomspace(1e-4, 5e-3, n))
            )

        steps.run(STEPS[3], zero_dynamics_step)

        def scenarios() -> None:
            names = ("h1-setpoint", "h1-paper-airframe", "h2-spiral", "h3-circle")
            r["trajectories"] = {n: _scenario(n, budget).run(backend=BACKEND) for n in names}
            h3 = load_scenario("h3-circle").data["reference"]
            r["h3"] = evidence.spin_and_orbit(
                r["trajectories"]["h3-circle"], float(h3["frequency"])
            )

        steps.run(STEPS[4], scenarios)
        r["basins"] = steps.run(STEPS[5], lambda: _basins(budget))
        r["flights"] = steps.run(
            STEPS[6],
            lambda: {k: _flight(k, budget) for k in ("relaxed_hover", "stabilized_output_zeroing")},
        )
        files = steps.run(STEPS[7], lambda: _figures(figures, r))
        h3 = r["trajectories"]["h3-circle"]
        files.append(
            steps.run(
                STEPS[8],
                lambda: animate(
                    h3, stable, work / "movie.mp4", speed=h3.t_end / budget.movie_seconds
                ),
            )
        )

        def report() -> list[claims.Claim]:
            runs = {
                **r["trajectories"],
                "relaxed-hover-move": r["flights"]["relaxed_hover"][1],
                "stabilized-oz-move": r["flights"]["stabilized_output_zeroing"][1],
            }
            files.extend(traj.save(data / f"{name}.nc") for name, traj in runs.items())
            table = _claims(r)
            analysis = {
                "budget": "quick" if budget is QUICK else "full",
                "claims": [c.to_dict() for c in table],
                "analyses": {k: rep.to_dict() for k, rep in r["reports"].items()},
            }
            files.append(_write_json(work / "analysis.json", analysis))
            pngs = {p.stem for p in figures.glob("*.png")}
            files.append(render_markdown(work / "report.md", table, analysis, pngs))
            files.append(render_html(work / "report.html", table, analysis, figures))
            return table

        table = steps.run(STEPS[9], report)
    return table, files
