"""``trirotor reproduce`` and ``trirotor bench`` (the checkout's benchmarks)."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from trirotor.cli._app import app
from trirotor.files import check_output_folder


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
