"""How the ``trirotor`` command runs its subcommands: errors, warnings, signals.

- bad input (:class:`~trirotor.errors.InputError`, a usage error, a file that cannot be read or
  written) prints one line, ``error: ...``, and exits with code 2;
- any other exception is an internal error: one line with a hint, exit code 1; ``trirotor
  --debug ...`` or ``TRIROTOR_DEBUG=1`` shows the traceback instead;
- warnings print as one line, ``warning: ...``;
- SIGINT and SIGTERM end the command at once (the work runs in a worker thread, so a long compiled
  call cannot delay them), after removing this process's temporary files and folders; exit code
  130 or 143. Exiting at once leaves multiprocessing's semaphores (a sweep's ``LocalCluster``)
  to its resource tracker process, which unlinks them; the tracker the command starts does so
  without its "leaked semaphore objects" warning, the expected consequence of the exit.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import typer
from typer.core import TyperGroup

from trirotor.errors import InputError
from trirotor.files import remove_pending

__all__ = ["DEBUG_ENV", "ReportingGroup", "debugging", "interrupt_hint", "set_debug"]

DEBUG_ENV = "TRIROTOR_DEBUG"
QUIET_TRACKER = "ignore:resource_tracker:UserWarning"
"""A warning filter for multiprocessing's resource tracker, which takes this process's ``-W``
options when it starts (see the module doc)."""
HINT = f"rerun with `trirotor --debug ...` or {DEBUG_ENV}=1 for the traceback"
_debug = False
_hints: list[str] = []


def set_debug(on: bool) -> None:
    """Show tracebacks of internal errors (the ``--debug`` flag)."""
    global _debug
    _debug = on


@contextlib.contextmanager
def interrupt_hint(text: str) -> Iterator[None]:
    """Within the block, an interrupt also prints ``text`` (e.g. how to resume the work)."""
    _hints.append(text)
    try:
        yield
    finally:
        _hints.remove(text)


def debugging() -> bool:
    """Whether tracebacks of internal errors are shown (``--debug`` or ``$TRIROTOR_DEBUG``)."""
    return _debug or os.environ.get(DEBUG_ENV, "") not in ("", "0")


def _one_line(text: str) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= 400 else line[:397] + "..."


def _usage_error_type() -> type[Exception]:
    return typer.BadParameter.__mro__[2]  # ClickException of the click that typer ships


def _report(exc: BaseException) -> int:
    """Print ``exc`` as one line and return the exit code."""
    if isinstance(exc, typer.Exit):
        return exc.exit_code
    if isinstance(exc, SystemExit):  # e.g. click's own exit when the output pipe closes
        return exc.code if isinstance(exc.code, int) else 1
    if isinstance(exc, typer.Abort):
        typer.echo("error: aborted", err=True)
        return 1
    if isinstance(exc, _usage_error_type()):
        typer.echo(f"error: {_one_line(exc.format_message())}", err=True)  # type: ignore[attr-defined]
        return 2
    if isinstance(exc, InputError):
        typer.echo(f"error: {_one_line(str(exc))}", err=True)
        return 2
    if isinstance(exc, OSError) and exc.filename is not None:
        typer.echo(f"error: {exc.filename}: {exc.strerror or exc}", err=True)
        return 2
    if debugging():
        raise exc
    typer.echo(f"internal error: {type(exc).__name__}: {_one_line(str(exc))} ({HINT})", err=True)
    return 1


def _show_warning(message: Any, category: type[Warning], *args: Any, **kwargs: Any) -> None:
    typer.echo(f"warning: {_one_line(str(message))}", err=True)


def _on_signal(signum: int, frame: Any) -> None:
    remove_pending()
    name = signal.Signals(signum).name
    bars = sys.modules.get("tqdm")  # not imported: no progress bar
    if bars is not None and getattr(bars.tqdm, "_instances", None):  # its line is left open
        sys.stderr.write("\n")
    sys.stderr.write(f"error: interrupted ({name}); nothing half-written was left behind\n")
    for hint in _hints:
        sys.stderr.write(f"{hint}\n")
    sys.stderr.flush()
    os._exit(128 + signum)


def _in_worker(work: Callable[[], Any]) -> Any:
    """``work()`` in a daemon thread while this (main) thread waits, so that signal handlers run
    within a fraction of a second however long a compiled call takes."""
    result: dict[str, Any] = {}

    def target() -> None:
        try:
            result["value"] = work()
        except BaseException as exc:  # handed to the main thread
            result["error"] = exc

    handlers = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        worker = threading.Thread(target=target, name="trirotor-command", daemon=True)
        worker.start()
        while worker.is_alive():
            worker.join(0.05)
    finally:
        for s, h in handlers.items():
            signal.signal(s, h)
    if "error" in result:
        raise result["error"]
    return result.get("value")


class ReportingGroup(TyperGroup):
    """The command group, with the error, warning and signal handling of the module doc."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        def work() -> Any:
            return super(ReportingGroup, self).main(
                args, prog_name, complete_var, standalone_mode=False, **extra
            )

        if not standalone_mode:
            return work()
        set_debug(False)
        show = warnings.showwarning
        warnings.showwarning = _show_warning
        options = list(sys.warnoptions)
        sys.warnoptions.append(QUIET_TRACKER)
        try:
            in_main = threading.current_thread() is threading.main_thread()
            value = _in_worker(work) if in_main else work()
            code = value if isinstance(value, int) else 0
        except BaseException as exc:
            code = _report(exc)
        finally:
            warnings.showwarning = show
            sys.warnoptions[:] = options
        sys.exit(code)
