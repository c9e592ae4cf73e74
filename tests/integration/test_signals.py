"""Signals and run statuses, with real processes and real integrations: SIGINT and SIGTERM end
the command within a second at any stage, leaving no temporary file or folder, no process of
its own (reproduce's kernel warm-up) and the previous result intact; a run whose law or vector
field turns non-finite ends ``non_finite`` and says what and when (both rows of the bad-input
catalogue, tests/bad_input.py)."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import psutil
import pytest

from tests.bad_input import case
from trirotor import QuaternionModel, preset
from trirotor.analysis import find_relative_equilibrium
from trirotor.simulation import simulate

ROOT = Path(__file__).resolve().parents[2]
LATENCY = 1.0
"""Seconds from the signal to the process's exit."""


def _start(args: list[str], cwd: Path) -> tuple[subprocess.Popen, list[str], threading.Thread]:
    """The command started, the characters of its stderr as they come, and their reader (which
    ends when every process holding the pipe has)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT)])}
    proc = subprocess.Popen(
        [sys.executable, "-m", "trirotor", *args], cwd=cwd, env=env, text=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    seen: list[str] = []

    def read() -> None:
        for ch in iter(lambda: proc.stderr.read(1), ""):
            seen.append(ch)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    return proc, seen, reader


def _children(pid: int) -> list[int]:
    """The processes ``pid`` started and has not yet waited for."""
    try:
        return [c.pid for c in psutil.Process(pid).children()]
    except psutil.NoSuchProcess:
        return []


def _ends_within(pid: int, seconds: float) -> bool:
    """Whether process ``pid`` (not this one's child) is gone or a zombie within ``seconds``."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.01)
    return False


class Stage:
    """The moment the command has had processes of its own (reproduce's kernel warm-up, a
    sweep's cluster) for ``seconds`` and, if given, shown ``text`` on stderr; it records those
    processes then."""

    def __init__(self, seconds: float = 0.0, text: str | None = None):
        self.seconds, self.text = seconds, text
        self.children: list[int] = []
        self.since = math.inf

    def __repr__(self) -> str:
        return f"Stage({self.seconds}, {self.text!r})"

    def __call__(self, proc: subprocess.Popen, seen: list[str]) -> bool:
        if math.isinf(self.since) and _children(proc.pid):
            self.since = time.monotonic()
        came = time.monotonic() - self.since >= self.seconds
        if came and (self.text is None or self.text in "".join(seen)):
            self.children = _children(proc.pid)
        return bool(self.children)


def _interrupt(
    proc: subprocess.Popen, seen: list[str], sig: int, when: float | str | Stage
) -> float:
    """Send ``sig`` once ``when`` seconds passed, the text ``when`` appeared on stderr or the
    moment ``when`` came; the seconds until the process exited."""
    start = time.monotonic()

    def waiting() -> bool:
        if isinstance(when, Stage):
            return not when(proc, seen)
        if isinstance(when, float):
            return time.monotonic() - start < when
        return when not in "".join(seen)

    while waiting():
        assert proc.poll() is None, f"ended before the signal: {''.join(seen)[-400:]}"
        assert time.monotonic() - start < 400, "the stage to interrupt never came"
        time.sleep(0.01)
    sent = time.monotonic()
    proc.send_signal(sig)
    proc.wait(timeout=30)
    return time.monotonic() - sent


# fmt: off
SIGNALS = [
    case("signals", "sigint-while-compiling", ["simulate", "h1-setpoint", "--set", "duration=1000", "--out", "out"], signal.SIGINT, 6.0, marks=[pytest.mark.slow]),
    case("signals", "sigterm-while-integrating", ["simulate", "h1-setpoint", "--set", "duration=1000", "--out", "out"], signal.SIGTERM, "%|", marks=[pytest.mark.slow]),
    case("signals", "sigint-while-reproducing", ["reproduce", "--quick", "--out", "out"], signal.SIGINT, Stage(1.0), marks=[pytest.mark.slow]),
]
# fmt: on


@pytest.mark.parametrize(("args", "sig", "when"), SIGNALS)
def test_signal_ends_the_command_within_a_second(tmp_path, args, sig, when):
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.txt").write_text("the previous result\n")
    if isinstance(when, Stage):
        when = Stage(when.seconds, when.text)  # this run's own
    proc, seen, _ = _start(args, tmp_path)
    latency = _interrupt(proc, seen, sig, when)
    print(f"{signal.Signals(sig).name} at {when!r}: exit after {latency:.3f} s")
    assert proc.returncode == 128 + sig, "".join(seen)[-400:]
    assert latency < LATENCY
    assert f"interrupted ({signal.Signals(sig).name})" in "".join(seen)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary sibling
    assert sorted(p.name for p in out.iterdir()) == ["earlier.txt"]
    if isinstance(when, Stage):  # the second process goes with the command
        assert all(_ends_within(pid, LATENCY) for pid in when.children)


@pytest.mark.slow  # the command starts its own LocalCluster (~15 s)
def test_sigint_of_a_sweep_on_its_own_cluster_prints_the_error_alone(tmp_path):
    """``trirotor sweep`` on its embedded LocalCluster, interrupted once its progress bar shows:
    the error and the resume hint, nothing from the cluster's processes (multiprocessing's
    resource tracker warned of the semaphores the exit leaves it to unlink), and the worker
    processes go with the command."""
    args = ["sweep", str(ROOT / "examples" / "basin.toml"), "--out", "basin.zarr"]
    proc, seen, reader = _start(args, tmp_path)
    stage = Stage(text="%|")
    latency = _interrupt(proc, seen, signal.SIGINT, stage)
    reader.join(timeout=30)
    assert not reader.is_alive(), "a process of the command still holds its stderr"
    err = "".join(seen)
    assert proc.returncode == 130, err[-400:]
    assert latency < LATENCY
    lines = err.replace("\r", "\n").splitlines()
    assert "error: interrupted (SIGINT); nothing half-written was left behind" in lines, err
    assert lines[-1].startswith("the finished chunks are in basin.zarr; continue with:"), err
    assert "warning" not in err.lower(), err
    assert all(_ends_within(pid, LATENCY) for pid in stage.children)


class _NaNAfter:
    """A controller whose torques turn non-finite after 0.05 s."""

    def __init__(self, u, bad):
        self.u, self.bad = jnp.asarray(u), bad

    def __call__(self, t, x):
        return jnp.where(t > 0.05, self.bad, 1.0) * self.u


@pytest.fixture(scope="module")
def paper():
    model = QuaternionModel(preset("paper"))
    hover = np.asarray(find_relative_equilibrium(model).quaternion_state)
    return model, hover, np.full(3, float(model.airframe.rotor_drags[0]) * 1942.17)


# fmt: off
STATUSES = [
    case("statuses", "nan-torque-adaptive", math.nan, {}, "non_finite", r"non-finite motor torque tau_1 = nan just after t = 0\.0500 s"),
    case("statuses", "inf-torque-adaptive", math.inf, {}, "non_finite", r"non-finite (motor torque tau_1 = inf|d/dt .* = -?(inf|nan)) just after t = 0\.0500 s"),
    case("statuses", "nan-torque-fixed-step", math.nan, {"solver": "rk4", "dt": 1e-3}, "non_finite", r"non-finite motor torque tau_1 = nan just after t = 0\.05\d* s"),
    case("statuses", "finite-step-limit-stays-max-steps", 1.0, {"max_steps": 5}, "max_steps", r"the solver reached its step limit at t = "),
]
# fmt: on


@pytest.mark.parametrize(("bad", "options", "status", "match"), STATUSES)
def test_non_finite_closed_loop_has_its_own_status(paper, bad, options, status, match):
    model, hover, u = paper
    traj = simulate(
        model,
        _NaNAfter(u, bad),
        hover,
        (0.0, 1.0),
        max_steps=options.pop("max_steps", 2000),
        **options,
    )
    assert traj.status == status, traj.message
    assert re.search(match, traj.message), traj.message
    assert np.all(np.isfinite(traj.x)) and np.all(np.diff(traj.t) > 0)
