"""The second process of ``trirotor.processes``: the value comes from another process, a failed
call is raised in the caller, and the process never outlives the context or the caller."""

from __future__ import annotations

import operator
import os
import signal
import subprocess
import sys
import threading
import time

import psutil
import pytest

from trirotor.processes import offloaded


def test_the_value_is_computed_in_another_process_at_the_niceness_asked():
    with offloaded(os.getpid) as job:
        assert job.result() == job.process.pid != os.getpid()
    with offloaded(os.nice, 0, nice=5) as job:
        assert job.result() == min(os.nice(0) + 5, 19)
    with offloaded(bytes.upper, b"x" * 3_000_000) as job:  # arguments of any size (on stdin)
        assert job.result() == b"X" * 3_000_000
    assert job.process.returncode == 0


def test_a_failed_call_is_raised_in_the_caller():
    with offloaded(operator.truediv, 1, 0) as job, pytest.raises(ZeroDivisionError):
        job.result()
    assert job.process.returncode == 1  # it did fail there first
    with offloaded(threading.Lock) as job:  # a value that does not pickle: computed here
        lock = job.result()
    assert job.process.returncode == 1 and lock.acquire(blocking=False)


def test_leaving_the_context_kills_the_process():
    with offloaded(time.sleep, 60) as job:
        pass
    assert job.process.returncode == -signal.SIGKILL


def test_the_process_ends_when_its_caller_dies_without_leaving():
    caller = subprocess.run(
        [sys.executable, "-c", (
            "import os, time\n"
            "from trirotor.processes import offloaded\n"
            "with offloaded(time.sleep, 60) as job:\n"
            "    print(job.process.pid, flush=True)\n"
            "    os._exit(0)\n"
        )], capture_output=True, text=True, check=True, timeout=60,
    )  # fmt: skip
    pid = int(caller.stdout)
    deadline = time.monotonic() + 5
    while psutil.pid_exists(pid) and psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
        assert time.monotonic() < deadline, "the second process outlived its caller"
        time.sleep(0.01)
