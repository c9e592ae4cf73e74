"""The trace store (trirotor.traces): a later process loads the traced program instead of tracing,
with results bit-identical to a plain trace; code the key cannot follow is never stored; a
damaged file is replaced; without JAX's compilation cache nothing is written; two processes that
need a program at once trace and compile it once."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Linearizes the paper's model (a trirotor function: stored) and a subclass defined here (a
# user's code: never stored); prints the Jacobians, how often each was traced and how many
# executables came from JAX's cache. With a barrier (a folder and a count), it first waits there
# for that many processes.
_SCRIPT = """
import json, os, sys, time
import jax, numpy as np
from jax._src import monitoring
from trirotor.jax_cache import enable_jax_cache
traced, loaded = [], []
monitoring.register_event_duration_secs_listener(
    lambda event, d, **kw: traced.append(kw.get("fun_name"))
    if event == "/jax/core/compile/jaxpr_trace_duration" else None)
monitoring.register_event_listener(
    lambda event, **kw: loaded.append(1) if event == "/jax/compilation_cache/cache_hits" else None)
if sys.argv[1]:
    enable_jax_cache(sys.argv[1])
from trirotor import EulerModel, preset
from trirotor.analysis.controllability import jacobians
if len(sys.argv) > 2:
    barrier, count = sys.argv[2], int(sys.argv[3])
    open(os.path.join(barrier, str(os.getpid())), "w").close()
    while len(os.listdir(barrier)) < count:
        time.sleep(0.01)

class UsersModel(EulerModel):
    pass

out = {}
for name, model in (("paper", EulerModel(preset("paper"))), ("users", UsersModel(preset("paper")))):
    x, u = np.linspace(0.1, 0.5, 15), np.array([1e-3, -2e-3, 3e-3])
    before = traced.count("flat")
    A, B = jacobians(model.F, x, u)
    out[name] = [np.asarray(A).tobytes().hex(), np.asarray(B).tobytes().hex()]
    out[name + " traced"] = traced.count("flat") - before
out["loaded"] = len(loaded)
print(json.dumps(out))
"""


def _started(cache: str, *barrier: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", _SCRIPT, cache, *barrier], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )  # fmt: skip


def _result(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-2000:]
    return json.loads(out.splitlines()[-1])


def _run(cache: str) -> dict:
    return _result(_started(cache))


@pytest.mark.slow  # four processes, each tracing and compiling the model's Jacobians (~10 s)
def test_a_later_process_loads_the_traced_program_and_computes_the_same_numbers(tmp_path):
    cache = tmp_path / "jax"
    plain = _run("")  # no compilation cache: no store
    assert not cache.exists()
    first = _run(str(cache))
    stored = sorted((cache / "trirotor-traces").glob("*.jaxexport"))
    assert len(stored) == 1  # the paper's model; the user's subclass is not keyed
    assert first["paper traced"] == 1  # exported from its trace
    second = _run(str(cache))
    assert second["paper traced"] == 0  # loaded, not traced
    assert second["users traced"] == 1  # traced in every process
    assert plain["paper"] == first["paper"] == second["paper"]  # bit for bit
    assert plain["users"] == first["users"] == second["users"]
    stored[0].write_bytes(b"not an exported program")  # damaged: exported again, replaced
    third = _run(str(cache))
    assert third["paper"] == plain["paper"] and third["paper traced"] == 1
    assert stored[0].read_bytes() != b"not an exported program"


@pytest.mark.slow  # two processes tracing and compiling the model's Jacobians (~10 s)
def test_two_processes_that_need_a_program_at_once_trace_and_compile_it_once(tmp_path):
    cache, barrier = tmp_path / "jax", tmp_path / "barrier"
    barrier.mkdir()
    procs = [_started(str(cache), str(barrier), "2") for _ in range(2)]
    first, second = (_result(p) for p in procs)
    assert len(os.listdir(barrier)) == 2  # both were past the barrier before either traced
    assert first["paper traced"] + second["paper traced"] == 1  # one exported, the other waited
    assert first["loaded"] + second["loaded"] >= 1  # ... and loaded the executable it compiled
    assert first["paper"] == second["paper"]
    assert first["users traced"] == second["users traced"] == 1  # a user's code: each its own
