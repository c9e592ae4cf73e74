"""``trirotor simulate``, ``animate``, ``view`` and ``sweep``: runs and what is made of them."""

from __future__ import annotations

import time
import tomllib
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from trirotor.cli._app import app
from trirotor.command import interrupt_hint
from trirotor.files import check_output_file, check_output_folder, temporary_file
from trirotor.model.airframe import resolve_airframe


def _parse_override(text: str) -> tuple[str, object]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise typer.BadParameter(
            f"--set {text!r}: expected key=value, e.g. reference.frequency=0.5"
        )
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word: a string
    return key.strip(), value


@app.command()
def simulate(
    scenario: Annotated[str, typer.Argument(help="shipped scenario name or scenario TOML file")],
    out: Annotated[Path, typer.Option(help="folder for the NetCDF result")] = Path("."),
    overrides: Annotated[
        list[str] | None, typer.Option("--set", help="override a key, e.g. --set duration=10")
    ] = None,
) -> None:
    """Run a scenario with a progress bar, print a summary and write SCENARIO.nc."""
    from trirotor.scenarios import load_scenario

    check_output_folder(out)
    sc = load_scenario(scenario)
    if overrides:
        sc = sc.with_overrides(dict(_parse_override(o) for o in overrides))
    target = check_output_file(out / f"{sc.name}.nc")
    start = time.perf_counter()
    traj = sc.run(progress=True)
    wall = time.perf_counter() - start
    path = traj.save(target)
    table = Table(title=f"scenario {sc.name!r}")
    table.add_column("quantity")
    table.add_column("value")
    table.add_row("status", traj.status)
    table.add_row("event", traj.message)
    if traj.output.shape[1]:
        table.add_row("final output error |h| (m)", f"{np.linalg.norm(traj.output[-1]):.3e}")
    if traj.reference.shape[1]:
        table.add_row("final position (m)", np.array2string(traj.position[-1], precision=4))
        table.add_row("final target (m)", np.array2string(traj.reference[-1], precision=4))
    phi, theta, _ = np.degrees(traj.euler[-1])
    table.add_row("final attitude phi, theta (deg)", f"{phi:.3f}, {theta:.3f}")
    speeds = np.abs(traj.rotor_speeds)
    table.add_row("rotor speed range (rad/s)", f"{speeds.min():.1f} .. {speeds.max():.1f}")
    table.add_row("wall time (s)", f"{wall:.2f}")
    table.add_row("written", str(path))
    Console().print(table)


@app.command()
def animate(
    trajectory: Annotated[
        Path, typer.Argument(help="a trajectory NetCDF file (trirotor simulate)")
    ],
    out: Annotated[Path, typer.Option(help="movie file (.mp4, or .gif)")] = Path("movie.mp4"),
    airframe: Annotated[
        str | None, typer.Option(help="preset or TOML file; default: the one the run recorded")
    ] = None,
    speed: Annotated[float, typer.Option(help="simulated seconds per second of video")] = 1.0,
) -> None:
    """Make the simulation movie (paper Fig. 6) from a saved trajectory."""
    from trirotor.trajectory import Trajectory
    from trirotor.viz.animation import animate as make_movie

    traj = Trajectory.load(trajectory)
    af = resolve_airframe(airframe or traj.settings.get("airframe", "paper"))
    path = make_movie(traj, af, out, speed=speed)
    typer.echo(f"written {path}")


@app.command()
def view(
    trajectories: Annotated[
        list[Path], typer.Argument(help="trajectory NetCDF files (trirotor simulate), overlaid")
    ],
    out: Annotated[Path, typer.Option(help="HTML file")] = Path("view.html"),
    airframe: Annotated[
        str | None,
        typer.Option(help="preset or TOML file for every run; default: the one each recorded"),
    ] = None,
) -> None:
    """Write an interactive 3D viewer of saved runs: one HTML file that opens from disk."""
    from trirotor.trajectory import Trajectory
    from trirotor.viz.viewer import view as make_viewer

    check_output_file(out)
    runs = [Trajectory.load(path) for path in trajectories]
    frames = resolve_airframe(airframe) if airframe else None
    viewer = make_viewer(runs, airframes=frames, names=[p.stem for p in trajectories])
    path = viewer.save(out)
    typer.echo(f"written {path} ({path.stat().st_size / 1e6:.1f} MB)")


@app.command()
def sweep(
    spec: Annotated[Path, typer.Argument(help="sweep spec TOML file (docs/sweeps.md)")],
    out: Annotated[
        Path | None, typer.Option(help="Zarr store; default NAME.zarr, NAME from the spec")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(help="a Dask scheduler's address; default an embedded LocalCluster"),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="continue the store at --out: run only missing chunks")
    ] = False,
    workers: Annotated[
        int | None,
        typer.Option(help="worker processes of the embedded LocalCluster; 0: no cluster, here"),
    ] = None,
    plot: Annotated[
        bool,
        typer.Option(
            "--plot",
            help="then draw STORE.png: a basin map (two state axes), a parameter map with the "
            "analytic stability boundary (two parameter axes) or Monte Carlo histograms (a "
            "random axis)",
        ),
    ] = False,
) -> None:
    """Run a parameter / initial-state sweep on Dask; each finished chunk is written to Zarr."""
    from trirotor.sweeps import load_spec
    from trirotor.sweeps import sweep as run_sweep

    parsed = load_spec(spec)
    store = out if out is not None else Path(f"{parsed.name}.zarr")
    picture = None
    if plot:  # the figure must be one the store can give, before any work
        from trirotor.sweeps.plan import make_plan
        from trirotor.viz.sweep_figures import figure_kind

        dims = {d.name: (d.sampled, d.is_state) for d in make_plan(parsed).dims}
        figure_kind(dims, parsed.metrics.keep)
        picture = check_output_file(store.with_suffix(".png"), "--plot")
    start = time.perf_counter()
    hint = f"the finished chunks are in {store}; continue with: trirotor sweep {spec} --out "
    with interrupt_hint(hint + f"{store} --resume"):
        ds = run_sweep(
            parsed, store, scheduler=scheduler, resume=resume, workers=workers, progress=True
        )
    runs = int(ds.attrs["runs"])
    typer.echo(f"{runs} runs in {time.perf_counter() - start:.1f} s, written {store}")
    if picture is not None:
        from trirotor.viz.plots import sweep_figure

        figure = sweep_figure(ds)
        with temporary_file(picture) as tmp:
            figure.savefig(tmp, dpi=120, format="png")
        typer.echo(f"written {picture}")
