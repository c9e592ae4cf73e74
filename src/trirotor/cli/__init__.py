"""The ``trirotor`` command: a thin typer layer over the public API, one module per group of
subcommands (``analysis``: model, analyze; ``runs``: simulate, animate, view, sweep;
``reproduce``: reproduce, bench)."""

from trirotor.cli import analysis, reproduce, runs  # noqa: F401  (they register the commands)
from trirotor.cli._app import app
from trirotor.cli.reproduce import CHECKOUT_ENV, NO_CHECKOUT, find_checkout

__all__ = ["CHECKOUT_ENV", "NO_CHECKOUT", "app", "find_checkout"]
