"""One Dask task: the runs of one chunk on the numba fast path, and their metrics.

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
from trirotor.simulation import simulate_ensemble
from trirotor.sweeps.metrics import run_metrics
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


def run_chunk(plan: Plan, chunk: tuple[int, ...], base: Setup | None) -> dict[str, np.ndarray]:
    """The chunk's metrics, each shaped as the chunk's region (then time, state for the
    trajectory). ``base`` is the setup of every run when the sweep has no parameter axes."""
    region = plan.region(chunk)
    n_parameters = len(plan.parameter_dims)
    setups, points = [], []
    for index in itertools.product(*(range(s.start, s.stop) for s in region)):
        setups.append(base if base is not None else _setup(plan, index[:n_parameters]))
        points.append(index[n_parameters:])
    data = plan.scenario.data
    X = initial_states(plan, setups, points)
    with _LOCK:
        runs = simulate_ensemble(
            [s.model for s in setups], [s.controller for s in setups], X,
            (0.0, float(data["duration"])), saveat=int(data.get("saveat", 1001)),
            backend="numba", settings={"sweep": plan.spec.name},
            faults=[list(s.faults) for s in setups], **dict(data.get("solver", {})),
        )  # fmt: skip
    values = run_metrics(runs, [s.hover for s in setups], plan.spec.metrics, sample_times(plan))
    shape = tuple(s.stop - s.start for s in region)
    return {k: v.reshape(shape + v.shape[1:]) for k, v in values.items()}
