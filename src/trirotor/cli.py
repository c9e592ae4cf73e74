"""The ``trirotor`` command: a thin typer layer over the public API."""

from __future__ import annotations

import json
import os
import sys
import time
import tomllib
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from trirotor.command import DEBUG_ENV, ReportingGroup, interrupt_hint, set_debug
from trirotor.files import check_output_file, check_output_folder
from trirotor.jax_cache import enable_jax_cache
from trirotor.model.airframe import Airframe, resolve_airframe
from trirotor.model.dynamics import EulerModel, QuaternionModel

app = typer.Typer(
    help="Nonlinear modeling, analysis and control of underactuated multirotor UAVs.",
    no_args_is_help=True,
    add_completion=False,
    cls=ReportingGroup,
)


@app.callback()
def main(
    ctx: typer.Context,
    debug: Annotated[
        bool, typer.Option("--debug", help=f"show tracebacks of internal errors (or {DEBUG_ENV}=1)")
    ] = False,
) -> None:
    """trirotor: the paper's trirotor UAV and any other multirotor, modeled and analysed."""
    set_debug(debug)
    if ctx.invoked_subcommand != "bench":  # the benchmarks measure compilation too
        enable_jax_cache()


class ReactionOption(StrEnum):
    physical = "physical"
    paper = "paper"


class RotorDragOption(StrEnum):
    absolute = "absolute"
    relative = "relative"


AirframeArg = Annotated[str, typer.Argument(help="preset name or airframe TOML file")]
JsonOption = Annotated[bool, typer.Option("--json", help="machine-readable output")]
ReactionArg = Annotated[
    ReactionOption, typer.Option(help="reaction-torque convention (docs/theory.md)")
]
RotorDragArg = Annotated[
    RotorDragOption, typer.Option(help="rotor drag on the absolute or relative spin rate")
]


def _load(spec: str) -> Airframe:
    return resolve_airframe(spec)  # an AirframeError is one line and exit code 2 (command.py)


def _airframe_table(af: Airframe) -> Table:
    table = Table(title=f"airframe {af.name!r}: {af.n_rotors} rotors", show_lines=False)
    table.add_column("quantity")
    table.add_column("symbol")
    table.add_column("value", justify="right")
    table.add_column("unit")
    fmt = lambda x: np.array2string(np.asarray(x), precision=5, separator=", ")  # noqa: E731
    table.add_row("mass", "m", fmt(af.mass), "kg")
    table.add_row("gravity", "g", fmt(af.gravity), "m/s^2")
    table.add_row("body inertia", "J_r", fmt(af.inertia), "kg m^2")
    table.add_row("body rotational drag", "D_r", fmt(af.body_drag), "N m s")
    for i, r in enumerate(af.rotors, start=1):
        table.add_row(f"rotor {i} position", f"r_{i}", fmt(r.position), "m")
        table.add_row(f"rotor {i} spin axis", f"a_{i}", fmt(r.axis), "-")
        table.add_row(f"rotor {i} handedness", "", f"{r.handedness:+d}", "-")
        table.add_row(f"rotor {i} thrust coefficient", f"k_{i}", fmt(r.thrust_coefficient), "N s^2")
        table.add_row(f"rotor {i} spin inertia", f"J_p{i}", fmt(r.spin_inertia), "kg m^2")
        table.add_row(f"rotor {i} drag", f"D_p{i}", fmt(r.drag), "N m s")
    return table


def _state_table(names_e: tuple[str, ...], names_q: tuple[str, ...]) -> Table:
    table = Table(title="state layout (inputs: motor torques tau_i, N m)")
    table.add_column("index", justify="right")
    table.add_column(f"Euler form ({len(names_e)} states, Eq. 5)")
    table.add_column(f"quaternion form ({len(names_q)} states, Eq. 19)")
    for i in range(len(names_q)):
        table.add_row(str(i), names_e[i] if i < len(names_e) else "", names_q[i])
    return table


@app.command()
def model(
    airframe: AirframeArg = "paper",
    latex: Annotated[
        bool, typer.Option("--latex", help="also print the Lagrangian state equations (LaTeX)")
    ] = False,
    as_json: JsonOption = False,
    reaction: ReactionArg = ReactionOption.physical,
    rotor_drag: RotorDragArg = RotorDragOption.absolute,
) -> None:
    """Show an airframe, its state layout and (with --latex) its equations of motion."""
    af = _load(airframe)
    options = {"reaction": reaction.value, "rotor_drag": rotor_drag.value}
    em, qm = EulerModel(af, **options), QuaternionModel(af, **options)
    equations = None
    if latex:
        from trirotor.model.symbolic import derive_euler_model, has_trirotor_layout

        layout = None if has_trirotor_layout(af) else af
        equations = derive_euler_model(layout, **options).latex()
    if as_json:
        out = {
            "airframe": af.to_dict(),
            "model": options,
            "inputs": list(em.input_names),
            "euler_states": list(em.state_names),
            "quaternion_states": list(qm.state_names),
        }
        if equations is not None:
            out["latex"] = equations
        typer.echo(json.dumps(out, indent=2))
        return
    console = Console()
    console.print(_airframe_table(af))
    console.print(_state_table(em.state_names, qm.state_names))
    console.print("reaction convention: {reaction}, rotor drag: {rotor_drag}".format(**options))
    if equations is not None:
        console.print(equations, markup=False, highlight=False, soft_wrap=True)


def _complex(z: complex) -> str:
    return f"{z.real:+.4g}{z.imag:+.4g}j" if abs(z.imag) > 0 else f"{z.real:+.4g}"


@app.command()
def analyze(
    airframe: AirframeArg = "paper",
    reaction: ReactionArg = ReactionOption.physical,
    rotor_drag: RotorDragArg = RotorDragOption.absolute,
    as_json: JsonOption = False,
    failed: Annotated[
        str | None,
        typer.Option(help="analyse the vehicle with these rotors stopped, e.g. 1,3 (1-based)"),
    ] = None,
    failures: Annotated[
        str | None,
        typer.Option(help="'all': a table over every single rotor, pair and triple failed"),
    ] = None,
) -> None:
    """Equilibria, the Theorem 1/2 verdict, controllability, relative degree, zero dynamics."""
    from trirotor.analysis.report import analyze as run_analysis

    af = _load(airframe)
    if failed is not None or failures is not None:
        model = EulerModel(af, reaction=reaction.value, rotor_drag=rotor_drag.value)
        _analyze_failures(model, failed, failures, as_json)
        return
    report = run_analysis(EulerModel(af, reaction=reaction.value, rotor_drag=rotor_drag.value))
    data = report.to_dict()
    if as_json:
        typer.echo(json.dumps(data, indent=2))
        return
    console = Console()
    table = Table(
        title=f"analysis of {af.name!r} ({reaction.value} reaction, {rotor_drag.value} rotor drag)"
    )
    table.add_column("item")
    table.add_column("result")
    for key in ("equilibrium", "relative_equilibrium"):
        e = data[key]
        table.add_row(key.replace("_", " "), e["message"])
        if e["exists"]:
            table.add_row(
                "",
                f"phi = {e['phi']:.6f}, theta = {e['theta']:.6f} rad, "
                f"psi_dot* = {e['yaw_rate']:.6g} rad/s, "
                f"Omega* = {np.round(e['rotor_speeds'], 4).tolist()} rad/s, "
                f"tau* = {np.array(e['torques']).round(9).tolist()} N m",
            )
    s = data["stabilizability"]
    table.add_row("LAS verdict (Theorems 1-2)", f"{s['verdict']}: {s['reason']}")
    if s["equilibrium_set"]:
        E = s["equilibrium_set"]
        table.add_row(
            "equilibrium set",
            f"dim {E['dimension']} (rank {E['rank']}, tol {E['tolerance']:.2e}), singular values "
            f"{np.array(E['singular_values']).round(6).tolist()}",
        )
    c = data["controllability"]
    if c:
        table.add_row(
            "controllability (yaw-free)",
            f"{c['n_states']} states: Kalman rank {c['kalman_rank']} (smallest singular value "
            f"{c['kalman_singular_values'][-1]:.3e}, tol {c['kalman_tolerance']:.1e}), PBH rank "
            f"{c['pbh_rank']} (min margin {c['pbh_min_margin']:.3e})",
        )
    o = data["output"]
    table.add_row(
        "position output", f"relative degree {o['relative_degree']}, alpha rank {o['alpha_rank']}"
    )
    table.add_row("alpha singular set", o["alpha_singular_set"])
    z = report.zero_dynamics
    if z is not None:
        eig = ", ".join(_complex(v) for v in z.eigenvalues)
        table.add_row(
            "zero dynamics",
            f"dim {z.dimension}, eigenvalues {eig}; {'stable' if z.stable else 'UNSTABLE'} "
            f"(max Re {z.max_real_part:+.4g}, psi's structural 0 excluded)",
        )
    for p in report.paper_comparison or []:
        table.add_row(p.equation, ("agrees" if p.agrees else f"differs: derived/paper = {p.ratio}"))
    console.print(table)


def _analyze_failures(
    model: EulerModel, failed: str | None, failures: str | None, as_json: bool
) -> None:
    """``analyze --failed`` / ``--failures all``: what flight remains (docs/failure.md)."""
    from trirotor.analysis.failure import FailureError, analyze_failure, check_failed, failure_sets

    n = model.n_inputs
    if failed is not None and failures is not None:
        raise FailureError("--failed and --failures: give one of them")
    if failures is not None:
        if failures != "all":
            raise FailureError(f"--failures: the only value is 'all', got {failures!r}")
        sets = failure_sets(n)
    else:
        try:
            numbers = [int(v) for v in str(failed).split(",")]
        except ValueError:
            raise FailureError(
                f"--failed: expected 1-based rotor numbers like 1,3, got {failed!r}"
            ) from None
        sets = [check_failed(n, numbers)]
    results = [analyze_failure(model, s) for s in sets]
    if as_json:
        typer.echo(json.dumps([r.to_dict() for r in results], indent=2))
        return
    table = Table(title=f"rotor failures of {model.airframe.name!r} (failed rotors stopped)")
    for column in ("failed", "at rest", "spinning", "Theorem 1/2", "LQR", "what remains"):
        table.add_column(column)

    def cell(h) -> str:
        if not h.solves:
            return "none"
        e = h.equilibrium
        spin = f"psi_dot {e.yaw_rate:.4g} rad/s, " if e.yaw_rate else ""
        return (
            f"{spin}margin {h.thrust_margin:+.3g} m g, |Omega|/hover {h.speed_ratio:.3g}, "
            f"|tau|/hover {h.torque_ratio:.3g}, tilt {h.tilt:.3g} rad"
            + (f", family dim {h.family_dimension}" if h.family_dimension else "")
        )

    for r in results:
        lqr = "-" if r.controllability is None else ("stabilizable" if r.stabilizable else "NOT")
        table.add_row(
            ",".join(map(str, r.failed)),
            cell(r.equilibrium),
            cell(r.relaxed_hover),
            r.verdict.verdict,
            lqr,
            r.summary,
        )
    Console(width=200).print(table)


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
    af = _load(airframe or traj.settings.get("airframe", "paper"))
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
    frames = _load(airframe) if airframe else None
    viewer = make_viewer(runs, airframes=frames, names=[p.stem for p in trajectories])
    path = viewer.save(out)
    typer.echo(f"written {path} ({path.stat().st_size / 1e6:.1f} MB)")


@app.command()
def reproduce(
    out: Annotated[Path, typer.Option(help="report folder")] = Path("trirotor-report"),
    quick: Annotated[
        bool, typer.Option("--quick", help="small budget: short runs, few samples (tests)")
    ] = False,
) -> None:
    """Reproduce the paper: every analysis and scenario, figures, movie and the claims report."""
    from trirotor.reproduce import reproduce as run_reproduction

    check_output_folder(out)
    result = run_reproduction(out, quick=quick, progress=True)
    table = Table(title=f"claims ({len(result.claims)}), {result.seconds:.0f} s")
    table.add_column("paper")
    table.add_column("verdict")
    table.add_column("computed")
    style = {"confirmed": "green", "refuted": "red"}
    for c in result.claims:
        table.add_row(c.where, f"[{style.get(c.verdict, 'yellow')}]{c.verdict}[/]", c.computed)
    console = Console()
    console.print(table)
    console.print(f"written {result.out / 'report.html'} and {len(result.files) - 1} more files")


CHECKOUT_ENV = "TRIROTOR_REPO"
"""Environment variable naming the repository checkout whose benchmarks/ `trirotor bench` runs."""

NO_CHECKOUT = (
    "error: trirotor bench runs the benchmarks/ folder of a clone of the trirotor repository "
    "(it is not part of the installed package); run it from inside a clone, or set "
    f"{CHECKOUT_ENV} to one"
)


def _is_checkout(folder: Path) -> bool:
    return (folder / "benchmarks" / "__init__.py").is_file() and (
        folder / "benchmarks" / "run.py"
    ).is_file()


def find_checkout(starts: list[Path] | None = None) -> Path | None:
    """The repository checkout holding ``benchmarks/`` (with ``__init__.py`` and ``run.py``), or
    None.

    Each folder of ``starts`` and its parents are tried in turn. By default, when the environment
    variable ``TRIROTOR_REPO`` is set, only the folder it names (not its parents); otherwise the
    package's own location first (an editable install or ``PYTHONPATH=src``: the benchmarks
    that match the code imported), then the current directory.
    """
    if starts is None:
        named = os.environ.get(CHECKOUT_ENV)
        if named:
            folder = Path(named).expanduser().resolve()
            return folder if _is_checkout(folder) else None
        starts = [Path(__file__).resolve().parent, Path.cwd()]
    for start in starts:
        start = start.resolve()
        for folder in (start, *start.parents):
            if _is_checkout(folder):
                return folder
    return None


def _benchmark_runner(checkout: Path):
    """The checkout's ``benchmarks.run`` module, imported with the checkout on ``sys.path``."""
    import importlib

    if str(checkout) not in sys.path:
        sys.path.insert(0, str(checkout))
    runner = importlib.import_module("benchmarks.run")
    found = Path(runner.__file__).resolve().parent
    if found != checkout / "benchmarks":
        typer.echo(
            f"error: imported benchmarks from {found}, not {checkout / 'benchmarks'}", err=True
        )
        raise typer.Exit(code=2)
    return runner


@app.command()
def bench(
    out: Annotated[Path, typer.Option(help="folder for bench.md and bench.json")] = Path("."),
    quick: Annotated[
        bool, typer.Option("--quick", help="short runs that only check the machinery")
    ] = False,
) -> None:
    """Benchmark the fast simulation path against numpy + solve_ivp, MuJoCo and JAX.

    Needs a clone of the repository: the suite is its benchmarks/ folder, not installed.
    """
    check_output_folder(out)
    checkout = find_checkout()
    if checkout is None:
        typer.echo(NO_CHECKOUT, err=True)
        raise typer.Exit(code=2)
    runner = _benchmark_runner(checkout)
    with Console().status("benchmarking (one process, one run; keep the machine idle)"):
        results, paths = runner.bench(out, quick=quick)
    Console().print(runner.to_markdown(results), markup=False, highlight=False)
    typer.echo(f"written {', '.join(str(p) for p in paths)}")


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
        int | None, typer.Option(help="worker processes of the embedded LocalCluster")
    ] = None,
    plot: Annotated[
        bool, typer.Option("--plot", help="then draw the basin map of two axes to STORE.png")
    ] = False,
) -> None:
    """Run a parameter / initial-state sweep on Dask; each finished chunk is written to Zarr."""
    from trirotor.sweeps import load_spec
    from trirotor.sweeps import sweep as run_sweep

    parsed = load_spec(spec)
    store = out if out is not None else Path(f"{parsed.name}.zarr")
    start = time.perf_counter()
    hint = f"the finished chunks are in {store}; continue with: trirotor sweep {spec} --out "
    with interrupt_hint(hint + f"{store} --resume"):
        ds = run_sweep(
            parsed, store, scheduler=scheduler, resume=resume, workers=workers, progress=True
        )
    runs = int(ds.attrs["runs"])
    typer.echo(f"{runs} runs in {time.perf_counter() - start:.1f} s, written {store}")
    if plot:
        from trirotor.viz.plots import basin_map_figure

        figure = basin_map_figure(ds)
        figure.savefig(store.with_suffix(".png"), dpi=120)
        typer.echo(f"written {store.with_suffix('.png')}")
