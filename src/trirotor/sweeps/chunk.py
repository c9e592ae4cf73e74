"""One Dask task: the runs of one chunk on the numba fast path, and their metrics, computed
from the kernels' outputs for the whole chunk at once (no Trajectory objects).

The chunk is one batch: at a fixed RK4 step (the sweeps' usual solver) the lanes kernel
integrates its runs in lockstep, otherwise the per-run batch kernel
(:func:`trirotor.simulation.fast.simulate.run_batch`).

A worker builds each parameter point's plant and controller (the scenario's setup) once and
keeps it for the later chunks of the same sweep; a sweep over initial states only is handed the
client's setup. The kernels are loaded from the disk cache the client filled.
"""

from __future__ import annotations

import itertools
import threading

import jax
import jax.numpy as jnp
import numpy as np

from trirotor.model.rotation import quaternion_from_euler
from trirotor.scenarios import Setup
from trirotor.simulation.api import ensemble_runs
from trirotor.simulation.runs import STATUSES, final_status
from trirotor.sweeps.metrics import RawRuns, run_metrics
from trirotor.sweeps.plan import Plan
from trirotor.sweeps.store import sample_times

__all__ = ["initial_states", "run_chunk"]

_LOCK = threading.Lock()
"""One batch at a time per process: numba's parallel kernels are not re-entrant."""
_SETUPS: dict[tuple[str, tuple[int, ...]], Setup] = {}


_quaternions = jax.jit(jax.vmap(quaternion_from_euler))


def _setup(plan: Plan, point: tuple[int, ...]) -> Setup:
    key = (plan.token, point)
    if key not in _SETUPS:
        if any(k[0] != plan.token for k in _SETUPS):
            _SETUPS.clear()  # another sweep's
        scenario, airframe = plan.point(point)
        _SETUPS[key] = scenario.setup(airframe)
    return _SETUPS[key]


def initial_states(plan: Plan, setups: list[Setup], points: list[tuple[int, ...]]) -> np.ndarray:
    """x0 of each run: its setup's initial state moved by the state axes at ``points`` (one
    index per state dimension)."""
    X = np.stack([s.x0 for s in setups])
    base_tilt = plan.scenario.data.get("initial", {}).get("tilt_deg", [0.0, 0.0, 0.0])
    tilt = np.tile(np.asarray(base_tilt, dtype=float), (len(X), 1))
    attitude = False
    dims = [d for d in plan.dims if d.is_state]
    for r, point in enumerate(points):
        for dim, i in zip(dims, point, strict=True):
            f = dim.fields[0]
            value = float(dim.values[i, 0])
            name = f.steps[0]
            if name in ("roll_deg", "pitch_deg", "yaw_deg"):
                tilt[r, ("roll_deg", "pitch_deg", "yaw_deg").index(name)] += value
                attitude = True
            elif name == "rotor_speed":
                X[r, slice(13, None) if f.steps[1] == "*" else 13 + f.steps[1]] += value
            else:
                X[r, (0 if name == "position" else 3) + f.steps[1]] += value
    if attitude:
        eta = np.array([[*s.hover.attitude, 0.0] for s in setups]) + np.radians(tilt)
        X[:, 6:10] = np.asarray(_quaternions(jnp.asarray(eta)))
    return X


def _raw_runs(setups: list[Setup], X: np.ndarray, data: dict, name: str) -> RawRuns:
    """The runs from the states X, each under its setup, on the numba fast path."""
    from trirotor.simulation.fast.simulate import integrate_runs  # numba: only when run

    runs = ensemble_runs(
        [s.model for s in setups], [s.controller for s in setups], X,
        (0.0, float(data["duration"])), saveat=int(data.get("saveat", 1001)),
        settings={"sweep": name}, faults=[list(s.faults) for s in setups],
        **dict(data.get("solver", {})),
    )  # fmt: skip
    with _LOCK:
        out, lowered = integrate_runs(runs)
    if not out["count"].all():
        raise ValueError("run: no finite state was saved")
    last = out["count"] - 1
    status = out["status"].copy()
    for i in np.flatnonzero(status == STATUSES.index("max_steps")):  # the rest are final
        final, _ = final_status(
            "max_steps", runs.plants[i], runs.controllers[i], float(out["t"][i, last[i]]),
            out["x"][i, last[i]],
        )  # fmt: skip
        status[i] = STATUSES.index(final)
    return RawRuns(
        out["t"], out["x"], out["r"], out["count"], status,
        np.array([lc.has_reference for lc in lowered]),
    )  # fmt: skip


def run_chunk(plan: Plan, chunk: tuple[int, ...], base: Setup | None) -> dict[str, np.ndarray]:
    """The chunk's metrics, each shaped as the chunk's region (then time, state for the
    trajectory). ``base`` is the setup of every run when the sweep has no parameter axes."""
    region = plan.region(chunk)
    n_parameters = len(plan.parameter_dims)
    setups, points = [], []
    for index in itertools.product(*(range(s.start, s.stop) for s in region)):
        setups.append(base if base is not None else _setup(plan, index[:n_parameters]))
        points.append(index[n_parameters:])
    X = initial_states(plan, setups, points)
    raw = _raw_runs(setups, X, plan.scenario.data, plan.spec.name)
    attitudes = np.array([s.hover.attitude for s in setups], dtype=float)
    values = run_metrics(raw, attitudes, plan.spec.metrics, sample_times(plan))
    shape = tuple(s.stop - s.start for s in region)
    return {k: v.reshape(shape + v.shape[1:]) for k, v in values.items()}
