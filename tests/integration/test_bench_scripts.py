"""`trirotor bench` and the benchmark scripts in fresh processes, as a user runs them (each
process imports JAX and the benchmarks: seconds each). Nothing here runs the benchmark itself."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import trirotor
from trirotor.cli import CHECKOUT_ENV, NO_CHECKOUT

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = Path(trirotor.__file__).resolve().parent


def test_bench_without_a_checkout_from_a_shell(tmp_path):
    """The same in a fresh process, as a user would see it: one line, no traceback."""
    env = {**os.environ, CHECKOUT_ENV: str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, "-c", "from trirotor.cli import app; app()", "bench", "--quick"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [NO_CHECKOUT]
    assert proc.stdout == ""
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_benchmark_scripts_run_from_anywhere(tmp_path):
    """`python benchmarks/run.py`, `baselines.py` and `wall_times.py` import the checkout's
    `benchmarks` package without it on the path (here: their --help, after the imports)."""
    env = {**os.environ, "PYTHONPATH": str(PACKAGE.parent)}
    scripts = (("run.py", "--quick"), ("baselines.py", "--check-reference"))
    for script, usage in (*scripts, ("wall_times.py", "--skip-full")):
        proc = subprocess.run(
            [sys.executable, str(ROOT / "benchmarks" / script), "--help"],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
        assert usage in proc.stdout
