"""A second Python process, for work that runs beside the caller's on another core (the
interpreter's lock keeps a thread from overlapping Python, JAX tracing or numba compiles).

The process is started without fork (JAX's threads make a fork unsafe), in a process group of its
own (a terminal's Ctrl-C reaches the caller alone), and killed when the caller leaves the
context. It is tied to the caller by its stdin: if the caller dies without leaving (a command's
signal handler exits at once, or it is killed), the pipe closes and the process exits (status 3).
"""

from __future__ import annotations

import contextlib
import pickle
import subprocess
import sys
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

__all__ = ["Offloaded", "offloaded", "python_process"]

T = TypeVar("T")

_LIFELINE = (  # the payload first, then the pipe waits for the caller's end; raw reads of fd 0
    # (a daemon thread blocked in sys.stdin's buffered reader aborts the interpreter's exit)
    "import os, sys, threading\n"
    "def _read(n):\n"
    "    data = bytearray()\n"
    "    while len(data) < n and (chunk := os.read(0, n - len(data))):\n"
    "        data += chunk\n"
    "    return bytes(data)\n"
    "def _lifeline():\n"
    "    while os.read(0, 65536):\n"
    "        pass\n"
    "    os._exit(3)\n"
    "payload = _read(int(sys.argv.pop(1)))\n"
    "threading.Thread(target=_lifeline, daemon=True).start()\n"
)

_CALL = (
    "import pickle\n"
    "function, args = pickle.loads(payload)\n"
    "out, sys.stdout = sys.stdout.buffer, sys.stderr\n"  # stray prints cannot spoil the result
    "out.write(pickle.dumps(function(*args)))\n"
    "out.flush()\n"
)


@contextlib.contextmanager
def python_process(
    script: str, *, payload: bytes = b"", nice: int = 0
) -> Iterator[subprocess.Popen]:
    """``python -c script`` as described in the module doc, which finds ``payload`` (sent
    on its stdin, any size) as the bytes ``payload``; its stdout is a pipe (bytes) and its
    stderr discarded, and ``nice`` is added to its niceness (a lower priority: it takes the
    cores that the caller and others leave idle). Killed, if still running, when the context
    is left."""
    code = f"{_LIFELINE}os.nice({int(nice)})\n{script}"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(len(payload))],
        stdin=subprocess.PIPE,  # held open by this process alone (close_fds)
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        process_group=0,
    )
    try:
        with contextlib.suppress(BrokenPipeError):  # a process that died first: its status says
            proc.stdin.write(payload)
            proc.stdin.flush()
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        with contextlib.suppress(BrokenPipeError):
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
    with python_process(_CALL, payload=pickle.dumps((function, args)), nice=nice) as proc:
        yield Offloaded(proc, function, args)
