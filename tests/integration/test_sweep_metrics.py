"""A sweep's stored metrics against the same runs as Trajectory objects: every metric computed
here from ``simulate_ensemble``'s trajectories by the definitions of
:mod:`trirotor.sweeps.metrics` (tilt by ``tilt_from_hover``), for runs that complete, stop
early (at a rotor-speed floor) and hit their step limit, on the lanes kernel and the per-run one.

Slow: the kernels (compiled, or loaded from the run's kernel cache) and two sweeps in this
process."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import trirotor as tr
from trirotor.control.relaxed_hover import tilt_from_hover
from trirotor.simulation.runs import STATUSES
from trirotor.sweeps import Grid, Metrics, SweepSpec
from trirotor.sweeps.chunk import initial_states
from trirotor.sweeps.plan import make_plan
from trirotor.sweeps.spec import METRICS

pytestmark = pytest.mark.slow

SAMPLES = 11


def _expected(run: tr.Trajectory, tilts, metrics: Metrics, times: np.ndarray) -> dict:
    """The metrics of one run from its Trajectory (``tilts``: of each state, rad)."""
    tilt = np.degrees(np.asarray(tilts(run.x)))
    error = np.linalg.norm(run.position - run.reference, axis=1)
    completed = run.status == "completed"
    settling = np.nan
    if completed:
        ok = (error <= metrics.settle_position) & (tilt <= metrics.settle_tilt_deg)
        for i in range(len(run.t)):  # the first sample from which on every one is ok
            if ok[i:].all():
                settling = run.t[i]
                break
    trajectory = np.full((len(times), run.x.shape[1]), np.nan)
    for k, s in enumerate(times):
        hit = np.flatnonzero(run.t == s)
        if hit.size:
            trajectory[k] = run.x[hit[0]]
    return {
        "status": STATUSES.index(run.status),
        "t_end": run.t[-1],
        "final_position_error": error[-1],
        "initial_tilt_deg": tilt[0],
        "final_tilt_deg": tilt[-1],
        "max_tilt_deg": tilt.max(),
        "rotor_speed_margin": np.abs(run.rotor_speeds).min() / np.abs(run.rotor_speeds[0]).max(),
        "settling_time": settling,
        "outcome": 2 if not completed else 0 if tilt[-1] < metrics.upright_deg else 1,
        "trajectory": trajectory,
    }


@pytest.mark.parametrize(
    "solver, statuses",
    [
        (  # a rotor-speed floor at half the initial speed stops about half the runs
            {"solver.solver": "rk4", "solver.dt": 1e-3, "solver.rotor_margin": 0.5},
            {"completed", "alpha_singular"},
        ),
        ({"solver.max_steps": 60}, {"max_steps"}),
    ],
    ids=["rk4-lanes", "tsit5-step-limit"],
)
def test_stored_metrics_are_those_of_the_runs_trajectories(tmp_path, solver, statuses):
    axes = (Grid("state.roll_deg", -70.0, 70.0, 5), Grid("state.pitch_deg", -40.0, 40.0, 3))
    metrics = Metrics(keep=METRICS, trajectory_samples=SAMPLES)
    overrides = {"duration": 2.0, "saveat": 101, **solver}
    spec = SweepSpec("relaxed-hover", axes, overrides, metrics, 6, "metrics-test")
    ds = tr.sweep(spec, tmp_path / "m.zarr", workers=0)

    plan = make_plan(spec)
    setup = plan.scenario.setup()
    points = [(i, j) for i in range(5) for j in range(3)]
    X = initial_states(plan, [setup] * len(points), points)
    runs = tr.simulate_ensemble(
        [setup.model] * len(X), [setup.controller] * len(X), X, (0.0, 2.0), saveat=101,
        backend="numba", **{k.removeprefix("solver."): v for k, v in solver.items()},
    )  # fmt: skip
    assert {r.status for r in runs} == statuses  # the cases the metrics meet
    times = ds.time.values
    assert len(times) == SAMPLES
    tilts = jax.jit(jax.vmap(lambda x: tilt_from_hover(x, setup.hover)))
    for (i, j), run in zip(points, runs, strict=True):
        want = _expected(run, tilts, metrics, times)
        cell = ds.isel(roll_deg=i, pitch_deg=j)
        for name, value in want.items():
            got = cell[name].values
            if name in ("status", "outcome"):
                assert int(got) == value, (name, i, j)
            else:
                np.testing.assert_allclose(got, value, rtol=1e-12, atol=0, err_msg=name)
