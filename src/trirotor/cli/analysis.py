"""``trirotor model`` and ``trirotor analyze`` (with ``--failed`` / ``--failures``)."""

from __future__ import annotations

import json
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from trirotor.cli._app import (
    AirframeArg,
    JsonOption,
    ReactionArg,
    ReactionOption,
    RotorDragArg,
    RotorDragOption,
    app,
)
from trirotor.model.airframe import Airframe, resolve_airframe
from trirotor.model.dynamics import EulerModel, QuaternionModel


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
        table.add_row(f"rotor {i} handedness", "", f"{int(r.handedness):+d}", "-")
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
    af = resolve_airframe(airframe)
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

    af = resolve_airframe(airframe)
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
