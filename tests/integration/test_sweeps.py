"""Sweeps against a real Dask cluster on 127.0.0.1: a scheduler and two worker processes
started and stopped here. A sweep completes; a worker killed with SIGKILL mid-sweep loses no
run; a ``trirotor sweep`` interrupted by SIGINT and resumed writes a store bit-identical to the
uninterrupted one, computing only the chunks it lacked. The workers load the kernels the test
process compiled (the session's kernel cache).

Slow: about 130 s here from an empty kernel cache (the kernels' compile ~40 s, the first
controller design in each process ~10-15 s, the interrupted ``trirotor sweep`` subprocess ~25 s).
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zarr
from distributed import Client

import trirotor as tr
from trirotor.sweeps import open_sweep, spec_from_toml

ROOT = Path(__file__).resolve().parents[2]

# One worker runs the module (xdist_group), so its module fixture runs once.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("sweeps")]

# 32 runs of 2 s in 16 chunks; rk4 at 20 us makes a chunk take ~0.2 s, so that a signal or a
# killed worker lands mid-sweep.
SPEC = """
name = "basin-test"
scenario = "relaxed-hover"
runs_per_chunk = 2

[overrides]
duration = 2.0
saveat = 201
solver = { solver = "rk4", dt = 2e-5 }

[[axes]]
field = "state.roll_deg"
start = -45.0
stop = 45.0
num = 4

[[axes]]
field = "state.pitch_deg"
start = -45.0
stop = 45.0
num = 8

[metrics]
trajectory_samples = 11
"""
CHUNKS = 16


def _env(kernel_cache: Path) -> dict[str, str]:
    return os.environ | {
        "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT)]),
        "TRIROTOR_CACHE_DIR": str(kernel_cache),
    }


class Cluster:
    """A scheduler and its workers (processes; no nanny, so SIGKILL kills a worker outright)."""

    def __init__(self, folder: Path, env: dict[str, str]):
        self.procs: list[subprocess.Popen] = []
        self.folder, self.env = folder, env
        file = folder / "scheduler.json"
        self._start("scheduler", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                    "--port", "0", "--no-dashboard", "--scheduler-file", str(file))  # fmt: skip
        self.address = self._address(file, deadline=time.monotonic() + 60)
        assert self.address.startswith("tcp://127.0.0.1:")
        self.workers = [
            self._start(
                f"w{i}",
                "distributed.cli.dask_worker",
                self.address,
                "--nthreads",
                "1",
                "--no-nanny",
                "--host",
                "127.0.0.1",
                "--name",
                f"w{i}",
                "--local-directory",
                str(folder),
                "--no-dashboard",
            )
            for i in range(2)
        ]
        with Client(self.address) as client:
            client.wait_for_workers(2, timeout=60)

    @staticmethod
    def _address(file: Path, deadline: float) -> str:
        """The scheduler's address from its file, once the file is whole: the scheduler writes
        it in place (not by rename), so a read can see it empty or half written."""
        while True:
            try:
                return json.loads(file.read_text())["address"]
            except (FileNotFoundError, json.JSONDecodeError, KeyError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    def _start(self, name: str, module: str, *args: str) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "wb")  # noqa: SIM115 (closed with the process)
        proc = subprocess.Popen(
            [sys.executable, "-m", module, *args], env=self.env, stdout=log, stderr=log
        )
        self.procs.append(proc)
        return proc

    def stop(self) -> None:
        for proc in reversed(self.procs):
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs:
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@pytest.fixture(scope="module")
def cluster(kernel_cache, tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("dask"), _env(kernel_cache))
    try:
        yield c
    finally:
        c.stop()


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "basin.toml"
    path.write_text(SPEC)
    return path


@pytest.fixture(scope="module")
def reference(cluster, spec_file, tmp_path_factory):
    """The uninterrupted sweep's store (this also compiles the kernels into the cache)."""
    out = tmp_path_factory.mktemp("ref") / "ref.zarr"
    tr.sweep(spec_file, out, scheduler=cluster.address)
    return out


def _done(path: Path) -> np.ndarray:
    return np.asarray(zarr.open_group(str(path), mode="r")["progress/done"][...], dtype=bool)


def _assert_identical(path: Path, reference: Path) -> None:
    a, b = open_sweep(path), open_sweep(reference)
    assert sorted(a.variables) == sorted(b.variables)
    for name in a.variables:
        assert a[name].values.tobytes() == b[name].values.tobytes(), name
    assert a.attrs["spec"] == b.attrs["spec"]
    assert _done(path).all()


def test_a_sweep_completes_on_a_real_cluster(reference):
    ds = open_sweep(reference)
    assert dict(ds.sizes) == {"roll_deg": 4, "pitch_deg": 8, "time": 11, "state": 16}
    assert _done(reference).shape == (4, 4) and _done(reference).all()
    assert np.array_equal(ds.roll_deg.values, np.linspace(-45, 45, 4))
    assert ds.status.attrs["flag_meanings"].split()[0] == "completed"
    assert np.isfinite(ds.final_tilt_deg.values).all() and np.isfinite(ds.t_end.values).all()
    # the runs are the starts asked for: the saved initial tilt is the grid's
    x0 = ds.trajectory.isel(time=0)
    assert float(x0.sel(state="x").max()) == pytest.approx(0.6)  # the scenario's start
    outcomes = set(np.unique(ds.outcome.values).tolist())
    assert outcomes <= {0, 1, 2} and np.all((ds.outcome == 2) == (ds.status != 0))


def test_sigint_then_resume_gives_the_uninterrupted_store(cluster, spec_file, reference, tmp_path):
    out = tmp_path / "interrupted.zarr"
    cmd = [sys.executable, "-c", "from trirotor.cli import app; app()", "sweep", str(spec_file),
           "--out", str(out), "--scheduler", cluster.address]  # fmt: skip
    proc = subprocess.Popen(cmd, env=cluster.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not (out.exists() and _done(out).any()) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.01)
        proc.send_signal(signal.SIGINT)
        signalled = time.monotonic()
        _, err = proc.communicate(timeout=60)
        assert time.monotonic() - signalled < 10, "SIGINT is honoured promptly"
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err.decode()
    assert "interrupted" in err.decode() and "--resume" in err.decode()
    done = _done(out)
    assert 0 < done.sum() < CHUNKS, "the signal should land mid-sweep"
    kept = {
        p: (p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
        for i, j in zip(*np.nonzero(done), strict=True)
        for pattern in (f"*/c/{i}/{j}", f"*/c/{i}/{j}/0/0")
        for p in out.glob(pattern)
        if p.is_file()
    }
    assert kept
    tr.sweep(spec_file, out, scheduler=cluster.address, resume=True)
    _assert_identical(out, reference)
    for p, (mtime, digest) in kept.items():  # the chunks stored before were not computed again
        assert (p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest()) == (mtime, digest)


PARAMETER_SPEC = """
name = "drag-test"
scenario = "relaxed-hover"
runs_per_chunk = 2

[overrides]
duration = 1.0
saveat = 101

[[axes]]
field = "state.position[0]"
values = [0.0, 0.25]

[[axes]]
field = "airframe.rotors[*].drag"
values = [1.8e-6, 2.4e-6]
"""


def test_a_parameter_sweep_designs_each_point_on_the_workers(cluster, tmp_path):
    """Each chunk is one drag value (the parameter axis comes first): the workers design its
    hover and controller; the runs equal a scenario run on that airframe, made here."""
    spec = spec_from_toml(PARAMETER_SPEC)
    ds = tr.sweep(spec, tmp_path / "drag.zarr", scheduler=cluster.address)
    assert list(ds.final_tilt_deg.dims) == ["drag", "position"]
    assert _done(tmp_path / "drag.zarr").shape == (2, 1)
    scenario = tr.load_scenario("relaxed-hover").with_overrides({"duration": 1.0, "saveat": 101})
    for i, drag in enumerate([1.8e-6, 2.4e-6]):
        data = tr.preset("paper").to_dict()
        for rotor in data["rotors"]:
            rotor["drag"] = drag
        setup = scenario.setup(tr.Airframe.from_dict(data))
        X = np.stack([setup.x0, setup.x0])
        X[1, 0] += 0.25
        runs = tr.simulate_ensemble(
            [setup.model] * 2, [setup.controller] * 2, X, (0.0, 1.0), saveat=101, backend="numba"
        )
        for j, run in enumerate(runs):
            cell = ds.isel(drag=i, position=j)
            assert float(cell.t_end) == run.t_end
            error = np.linalg.norm(run.position[-1] - run.reference[-1])
            assert float(cell.final_position_error) == error
    assert not np.array_equal(ds.final_tilt_deg.values[0], ds.final_tilt_deg.values[1])


def test_a_worker_killed_mid_sweep_loses_no_run(cluster, spec_file, reference, tmp_path):
    out = tmp_path / "killed.zarr"
    errors: list[BaseException] = []

    def run() -> None:
        try:
            tr.sweep(spec_file, out, scheduler=cluster.address)
        except BaseException as exc:  # reported by the test thread
            errors.append(exc)

    thread = threading.Thread(target=run)
    victim = cluster.workers[1]
    with Client(cluster.address) as client:
        address = next(
            a for a, w in client.scheduler_info()["workers"].items() if w["name"] == "w1"
        )
        thread.start()
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            keys = client.processing().get(address, ())
            busy = [k for k in keys if not str(k).endswith(("-plan", "-setup"))]
            if out.exists() and _done(out).any() and busy:
                break
            time.sleep(0.01)
        assert not _done(out).all(), "the kill should land mid-sweep"
        victim.send_signal(signal.SIGKILL)
        thread.join(timeout=120)
        assert victim.wait(timeout=10) == -signal.SIGKILL
        assert len(client.scheduler_info()["workers"]) == 1
    assert not thread.is_alive() and not errors, errors
    _assert_identical(out, reference)


def test_a_sweep_in_this_process_writes_the_cluster_s_store(spec_file, reference, tmp_path):
    """workers=0 runs the same chunks without a cluster: the store is bit-identical."""
    out = tmp_path / "here.zarr"
    tr.sweep(spec_file, out, workers=0)
    _assert_identical(out, reference)


FAULT_SPEC = """
name = "fault-test"
scenario = "relaxed-hover"
runs_per_chunk = 2

[overrides]
duration = 1.0
saveat = 101
fault = { kind = "loss_of_effectiveness", rotors = [1], time = 0.5, factor = 0.5 }

[[axes]]
field = "state.position[0]"
values = [0.0, 0.25]
"""


def test_a_sweep_flies_its_scenario_s_plant_fault(tmp_path):
    """A plant fault of the base scenario reaches the sweep's runs: they equal the scenario's own
    faulted runs, and differ from the fault-free ones after the fault."""
    ds = tr.sweep(spec_from_toml(FAULT_SPEC), tmp_path / "fault.zarr", workers=0)
    fault = {"kind": "loss_of_effectiveness", "rotors": [1], "time": 0.5, "factor": 0.5}
    base = tr.load_scenario("relaxed-hover").with_overrides({"duration": 1.0, "saveat": 101})
    for overrides, equal in (({"fault": fault}, True), ({}, False)):
        setup = base.with_overrides(overrides).setup()
        X = np.stack([setup.x0, setup.x0])
        X[1, 0] += 0.25
        runs = tr.simulate_ensemble(
            [setup.model] * 2, [setup.controller] * 2, X, (0.0, 1.0), saveat=101,
            backend="numba", faults=[list(setup.faults)] * 2,
        )  # fmt: skip
        for j, run in enumerate(runs):
            error = np.linalg.norm(run.position[-1] - run.reference[-1])
            cell = float(ds.isel(position=j).final_position_error)
            assert bool(cell == error) is equal, (overrides, cell, error)
