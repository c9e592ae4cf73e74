"""The threads that run a batch's chunks (trirotor.simulation.fast.simulate.in_threads): every item
once, on several threads at once, and Ctrl-C honoured while they run."""

from __future__ import annotations

import signal
import threading
import time

import pytest

from trirotor.simulation.fast.simulate import in_threads


def test_every_item_is_run_once_in_chunks_on_the_threads():
    chunks, names = [], set()
    lock = threading.Lock()

    def call(lo: int, hi: int) -> None:
        time.sleep(0.001)  # as a kernel does, without the GIL
        with lock:
            chunks.append((lo, hi))
            names.add(threading.current_thread().name)

    in_threads(call, 1000, threads=3)
    items = sorted(i for lo, hi in chunks for i in range(lo, hi))
    assert items == list(range(1000))
    assert len(chunks) > 3 and len(names) == 3
    chunks.clear()
    in_threads(call, 5, threads=1)  # one thread: the caller's, in one call
    assert chunks == [(0, 5)]


def test_ctrl_c_stops_the_threads_taking_chunks():
    started = []

    def call(lo: int, hi: int) -> None:
        started.append(lo)
        time.sleep(0.05)

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    signal.setitimer(signal.ITIMER_REAL, 0.2)
    t = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            in_threads(call, 10_000, threads=2)  # 100 s of chunks
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    at_interrupt = len(started)
    assert time.perf_counter() - t < 0.5
    time.sleep(0.3)  # the chunks running at the interrupt end; no others start (else ~12 more)
    assert len(started) <= at_interrupt + 2
