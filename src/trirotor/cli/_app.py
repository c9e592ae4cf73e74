"""The ``trirotor`` command group: the app, its global options and the shared arguments."""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated

import typer

from trirotor.command import DEBUG_ENV, ReportingGroup, debugging, set_debug
from trirotor.jax_cache import enable_jax_cache, quiet_cache_loads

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
        folder = enable_jax_cache()
        if folder is not None and not debugging():
            quiet_cache_loads()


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
