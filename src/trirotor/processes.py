"""A second Python process, for work that runs beside the caller's on another core (the
interpreter's lock keeps a thread from overlapping Python, JAX tracing or numba compiles).

The process is started without fork (JAX's threads make a fork unsafe), in a process group of its
own (a terminal's Ctrl-C reaches the caller alone), and killed when the caller leaves the
context. It is tied to the caller by its stdin: if the caller dies without leaving (a command's
signal handler exits at once, or it is killed), the pipe closes and the process exits (status 3).
"""

from __future__ import annotations

import base64
import contextlib
import pickle
import subprocess
import sys
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

__all__ = ["Offloaded", "offloaded", "python_process"]

T = TypeVar("T")

_LIFELINE = (
    "import os, sys, threading\n"
    "threading.Thread(target=lambda: (sys.stdin.read(), os._exit(3)), daemon=True).start()\n"
)

_CALL = (
    "import base64, pickle\n"
    "function, args = pickle.loads(base64.b64decode(sys.argv[1]))\n"
    "out, sys.stdout = sys.stdout.buffer, sys.stderr\n"  # stray prints cannot spoil the result
    "out.write(pickle.dumps(function(*args)))\n"
    "out.flush()\n"
)


@contextlib.contextmanager
def python_process(
    script: str, *args: str, text: bool = True, nice: int = 0
) -> Iterator[subprocess.Popen]:
    """``python -c script args...`` as described in the module doc, its stdout a pipe (text or
    bytes) and its stderr discarded, ``nice`` added to its niceness (a lower priority: it takes
    the cores that the caller and others leave idle); killed, if still running, when the context
    is left."""
    proc = subprocess.Popen(
        [sys.executable, "-c", f"{_LIFELINE}os.nice({int(nice)})\n{script}", *args],
        stdin=subprocess.PIPE,  # held open by this process alone (close_fds)
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=text,
        process_group=0,
    )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        proc.stdin.close()
        proc.stdout.close()


class Offloaded(Generic[T]):
    """``function(*args)`` running in a second process (:func:`offloaded`)."""

    def __init__(self, process: subprocess.Popen, function: Callable[..., T], args: tuple):
        self.process, self._function, self._args = process, function, args

    def result(self) -> T:
        """The call's value, once the process has returned it. If the process failed (the call
        raised, or the process could not start its work or was killed), the call runs here, so
        that its errors are raised in the caller as they would be without a second process."""
        data = self.process.stdout.read()
        if self.process.wait() == 0:
            with contextlib.suppress(Exception):
                return pickle.loads(data)
        return self._function(*self._args)


@contextlib.contextmanager
def offloaded(function: Callable[..., T], *args: object, nice: int = 0) -> Iterator[Offloaded[T]]:
    """Start ``function(*args)`` in a second process (``nice`` as in :func:`python_process`) and
    yield an :class:`Offloaded`, whose ``result()`` waits for its value; the process ends with
    the context. ``function`` must be importable by its module and name, and the arguments and
    the value picklable."""
    call = base64.b64encode(pickle.dumps((function, args))).decode("ascii")
    with python_process(_CALL, call, text=False, nice=nice) as proc:
        yield Offloaded(proc, function, args)
