"""The command's JAX cache from a user's point of view: a second `trirotor analyze` loads what the
first compiled, prints the same report and nothing on stderr (no log lines of XLA's cache
loader)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow  # two analyses in fresh processes, about 15 s


def test_a_warm_command_prints_the_same_report_and_no_loader_log(tmp_path):
    env = {**os.environ, "TRIROTOR_JAX_CACHE_DIR": str(tmp_path / "jax")}
    env.pop("TRIROTOR_DEBUG", None)

    def analyze() -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "trirotor", "analyze", "paper", "--json"],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )

    cold = analyze()
    assert cold.returncode == 0, cold.stderr
    assert any((tmp_path / "jax").iterdir()), "the cold run wrote no compiled computation"
    warm = analyze()
    assert warm.returncode == 0, warm.stderr
    assert warm.stderr == "", warm.stderr
    assert warm.stdout == cold.stdout
