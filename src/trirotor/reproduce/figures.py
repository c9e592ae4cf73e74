"""The report's figures, drawn from the evidence (:mod:`trirotor.reproduce.evidence_types`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from matplotlib.figure import Figure

from trirotor.model.airframe import Airframe, preset
from trirotor.reproduce.evidence_types import (
    Analyses,
    BasinEvidence,
    FlightEvidence,
    ScenarioRuns,
    TheoremEvidence,
    ZeroDynamicsEvidence,
)
from trirotor.trajectory import Trajectory
from trirotor.viz import plots
from trirotor.viz.animation import animate
from trirotor.viz.sweep_figures import draw_outcomes

__all__ = [
    "FIGURE_DPI",
    "basin_figure",
    "draw_scenarios",
    "write_figures",
    "write_scenario_figures",
]

FIGURE_DPI = 90


def basin_figure(basins: BasinEvidence) -> Figure:
    """The h1 / h2 basin maps side by side, one row per airframe: each roll x pitch start
    coloured by its outcome (upright hover, another attitude, stopped and why)."""
    airframes = list(basins.h1)
    fig = Figure(figsize=(10, 4.6 * len(airframes)), layout="constrained")
    axes = fig.subplots(len(airframes), 2, squeeze=False)
    for row, airframe in zip(axes, airframes, strict=True):
        for ax, (output, b) in zip(
            row, (("h1", basins.h1[airframe]), ("h2", basins.h2[airframe])), strict=True
        ):
            handles = draw_outcomes(ax, b.grid, "roll_deg", "pitch_deg")
            ax.legend(handles=handles, fontsize=7, loc="upper right", framealpha=0.8)
            ax.set_title(
                f"{output} ({b.scenario}), {airframe} preset: "
                f"{b.upright.mean():.0%} upright (< {b.upright_deg:g} deg)",
                fontsize=10,
            )
    fig.suptitle(
        "Basins of h1 (set-point) and h2 (spiral) over initial roll x pitch offsets "
        "from the hover attitude"
    )
    return fig


def _save_figure(fig: Figure, folder: Path, name: str) -> list[Path]:
    """The figure as PNG and SVG, in one layout: the constrained layout found for the PNG is kept
    for the SVG (solving it again took about a third of each save)."""
    png, svg = folder / f"{name}.png", folder / f"{name}.svg"
    fig.savefig(png, dpi=FIGURE_DPI)
    fig.set_layout_engine("none")
    fig.savefig(svg, dpi=FIGURE_DPI)
    return [png, svg]


def _save_runs(
    folder: Path, *figures: tuple[str, Callable[[Trajectory], Figure], Trajectory]
) -> list[Path]:
    """Each (name, figure of a run, the run) saved by :func:`_save_figure`."""
    return [p for name, make, traj in figures for p in _save_figure(make(traj), folder, name)]


def write_scenario_figures(folder: Path, runs: ScenarioRuns) -> list[Path]:
    """The scenarios' figures (paper Fig. 3-6, and h1 on the paper airframe) into ``folder``,
    as PNG and SVG."""
    return _save_runs(
        folder,
        ("fig3_spiral_3d", plots.fig3_trajectory_3d, runs.h2_spiral),
        ("fig4_spiral", plots.fig4_time_histories, runs.h2_spiral),
        ("fig5_circle", plots.fig5_circle_time_histories, runs.h3_circle),
        ("fig6_circle_3d", plots.fig6_circle_3d, runs.h3_circle),
        ("h1_paper_airframe", plots.fig4_time_histories, runs.h1_paper_airframe),
    )


def draw_scenarios(
    work: Path, runs: ScenarioRuns, airframe: Airframe, movie_seconds: float
) -> tuple[list[Path], Path]:
    """The scenarios' figures into ``work``/figures and the movie of h3 (on ``airframe``,
    ``movie_seconds`` long) as ``work``/movie.mp4; matplotlib alone, so the pipeline draws them
    in a second process while the flights and basins run."""
    h3 = runs.h3_circle
    movie = animate(h3, airframe, work / "movie.mp4", speed=h3.t_end / movie_seconds)
    return write_scenario_figures(work / "figures", runs), movie


def write_figures(
    folder: Path,
    flights: FlightEvidence,
    zero_dynamics: ZeroDynamicsEvidence,
    theorems: TheoremEvidence,
    analyses: Analyses,
    basins: BasinEvidence,
) -> list[Path]:
    """The report's other figures (the flights, the zero-dynamics map, the singular values and
    the basin maps) into ``folder``, as PNG and SVG."""
    files = _save_runs(
        folder,
        ("relaxed_hover_move", plots.fig4_time_histories, flights.relaxed_hover.move),
        ("relaxed_hover_move_3d", plots.fig3_trajectory_3d, flights.relaxed_hover.move),
        ("stabilized_oz_move", plots.fig4_time_histories, flights.stabilized_output_zeroing.move),
    )
    markers = {
        n: (float(af.body_drag[0, 0]), float(af.inertia[0, 0]))
        for n, af in ((n, preset(n)) for n in ("paper", "stable", "balanced"))
    }
    files += _save_figure(
        plots.zero_dynamics_map_figure(zero_dynamics.map, markers), folder, "zero_dynamics_map"
    )
    files += _save_figure(
        plots.singular_values_figure(
            theorems.balanced.equilibrium_set, analyses.physical.controllability
        ),
        folder,
        "singular_values",
    )
    files += _save_figure(basin_figure(basins), folder, "basins_h1_h2")
    return files
