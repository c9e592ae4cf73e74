"""The report's figures, drawn from :class:`~trirotor.reproduce.evidence_types.Evidence`."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from trirotor.model.airframe import preset
from trirotor.reproduce.evidence_types import Basin, Evidence
from trirotor.viz import plots

__all__ = ["FIGURE_DPI", "basin_figure", "write_figures"]

FIGURE_DPI = 90


def basin_figure(basins: Iterable[tuple[str, Basin]]) -> Figure:
    """Final tilt against initial tilt for every run of the h1 / h2 basin comparison."""
    basins = list(basins)
    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.add_subplot()
    for (label, b), marker in zip(basins, "os^v", strict=False):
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
    ax.axhline(basins[0][1].upright_deg, color="crimson", ls="--", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("initial tilt from the upright hover attitude (deg)")
    ax.set_ylabel("final tilt (deg); x: run stopped early")
    ax.set_title("Basin comparison of h1 (set-point) and h2 (spiral) over initial attitudes")
    ax.legend(fontsize=8)
    return fig


def _save_figure(fig: Figure, folder: Path, name: str) -> list[Path]:
    paths = [folder / f"{name}.png", folder / f"{name}.svg"]
    for p in paths:
        fig.savefig(p, dpi=FIGURE_DPI)
    return paths


def write_figures(folder: Path, ev: Evidence) -> list[Path]:
    """Every figure of the report into ``folder``, as PNG and SVG."""
    runs, flights = ev.scenarios, ev.flights
    files = []
    for name, make, traj in (
        ("fig3_spiral_3d", plots.fig3_trajectory_3d, runs.h2_spiral),
        ("fig4_spiral", plots.fig4_time_histories, runs.h2_spiral),
        ("fig5_circle", plots.fig5_circle_time_histories, runs.h3_circle),
        ("fig6_circle_3d", plots.fig6_circle_3d, runs.h3_circle),
        ("h1_paper_airframe", plots.fig4_time_histories, runs.h1_paper_airframe),
        ("relaxed_hover_move", plots.fig4_time_histories, flights.relaxed_hover.move),
        ("relaxed_hover_move_3d", plots.fig3_trajectory_3d, flights.relaxed_hover.move),
        ("stabilized_oz_move", plots.fig4_time_histories, flights.stabilized_output_zeroing.move),
    ):
        files += _save_figure(make(traj), folder, name)
    markers = {
        n: (float(af.body_drag[0, 0]), float(af.inertia[0, 0]))
        for n, af in ((n, preset(n)) for n in ("paper", "stable", "balanced"))
    }
    files += _save_figure(
        plots.zero_dynamics_map_figure(ev.zero_dynamics.map, markers), folder, "zero_dynamics_map"
    )
    files += _save_figure(
        plots.singular_values_figure(
            ev.theorems.balanced.equilibrium_set, ev.analyses.physical.controllability
        ),
        folder,
        "singular_values",
    )
    files += _save_figure(basin_figure(ev.basins.labelled()), folder, "basins_h1_h2")
    return files
