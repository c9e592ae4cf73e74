"""The trace store (trirotor.traces): a later process loads the traced program instead of tracing,
with results bit-identical to a plain trace; code the key cannot follow is never stored; a
damaged file is replaced; without JAX's compilation cache nothing is written."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Linearizes the paper's model (a trirotor function: stored) and a subclass defined here (a
# user's code: never stored); prints the Jacobians and how often each was traced.
_SCRIPT = """
import json, sys
import jax, numpy as np
from jax._src import monitoring
from trirotor.jax_cache import enable_jax_cache
traced = []
monitoring.register_event_duration_secs_listener(
    lambda event, d, **kw: traced.append(kw.get("fun_name"))
    if event == "/jax/core/compile/jaxpr_trace_duration" else None)
if sys.argv[1]:
    enable_jax_cache(sys.argv[1])
from trirotor import EulerModel, preset
from trirotor.analysis.controllability import jacobians

class UsersModel(EulerModel):
    pass

out = {}
for name, model in (("paper", EulerModel(preset("paper"))), ("users", UsersModel(preset("paper")))):
    x, u = np.linspace(0.1, 0.5, 15), np.array([1e-3, -2e-3, 3e-3])
    before = traced.count("flat")
    A, B = jacobians(model.F, x, u)
    out[name] = [np.asarray(A).tobytes().hex(), np.asarray(B).tobytes().hex()]
    out[name + " traced"] = traced.count("flat") - before
print(json.dumps(out))
"""


def _run(cache: str) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", _SCRIPT, cache], capture_output=True, text=True, cwd=ROOT,
        timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.splitlines()[-1])


@pytest.mark.slow  # four processes, each tracing and compiling the model's Jacobians (~10 s)
def test_a_later_process_loads_the_traced_program_and_computes_the_same_numbers(tmp_path):
    cache = tmp_path / "jax"
    plain = _run("")  # no compilation cache: no store
    assert not cache.exists()
    first = _run(str(cache))
    stored = sorted((cache / "trirotor-traces").iterdir())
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
