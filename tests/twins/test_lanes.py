"""The lanes kernel (``simulate_lanes``: RK4 runs in lockstep, LANES at a time) against the per-run
kernel (``simulate_runs``) on the same runs: every output equal, bit for bit, with the
statuses of runs that stop at t0, part way and at max_steps, in full and partial blocks, with
per-run airframes, limits and references.

Small sizes: 20 runs (a full block of 16 and a partial one of 4), a few hundred steps.
"""

from __future__ import annotations

import math

import equinox as eqx
import numpy as np
import pytest

from trirotor import QuaternionModel, preset
from trirotor.control.references import SetPoint, Switched
from trirotor.scenarios import load_scenario
from trirotor.simulation.fast import compile_model
from trirotor.simulation.fast.simulate import run_batch
from trirotor.simulation.runs import STATUSES, SimulationOptions
from trirotor.simulation.steps import closed_loop_jumps, fixed_step_count, fixed_step_grid

N = 20

# The tests that run the lanes entry are slow: its compile (about 20 s) is needed by nothing else in
# the developer's loop (the sweeps on it are slow tests). One worker runs them (xdist_group), so
# that the other does not wait on the entry's lock while the first compiles it.
pytestmark = pytest.mark.xdist_group("lanes")


def _both(plant, controller, x0s, span, opts, limits=None, ps=None, cps=None, saveat=7):
    """(lanes, per-run batch) raw outputs of the same runs."""
    kernels = compile_model(plant, controller=controller)
    lowered = kernels.lower(controller)
    n = len(x0s)
    if ps is None:
        ps = np.tile(kernels.parameters(plant.airframe), (n, 1))
    if cps is None:
        cps = np.tile(lowered.params, (n, 1))
    if limits is None:
        row = [0.0, math.inf, opts.max_position, opts.max_body_rate, opts.alpha_rcond]
        limits = np.tile(row, (n, 1))
    jumps = np.asarray(closed_loop_jumps([controller], *span), dtype=float)
    ts = np.linspace(*span, saveat)
    args = (kernels, lowered, x0s, ps, cps, limits, ts, opts, *span, jumps)
    return run_batch(*args, lanes=True), run_batch(*args, lanes=False)


def _assert_same(lanes, batch):
    assert lanes.keys() == batch.keys()
    for key in batch:
        np.testing.assert_array_equal(lanes[key], batch[key], err_msg=key)


@pytest.fixture(scope="module")
def h2_spiral():
    return load_scenario("h2-spiral").build()


@pytest.mark.slow  # compiles the lanes entry
def test_lanes_equal_batch_with_runs_that_stop(h2_spiral, rng):
    """Output zeroing (the decoupled law, alpha watched): one run stops at t0 on the rotor
    floor, one at t0 as non-finite, one at t0 on alpha's rank (an rcond limit near 1), one part
    way by divergence; the others complete. The references differ between runs."""
    plant, controller, x0 = h2_spiral
    opts = SimulationOptions(solver="rk4", dt=1e-3)
    x0s = np.tile(x0, (N, 1))
    x0s[:, 0:3] += rng.normal(scale=0.2, size=(N, 3))
    x0s[2, 5] = math.nan
    kernels = compile_model(plant, controller=controller)
    cps = np.tile(kernels.lower(controller).params, (N, 1))
    cps[1::2, 1:4] *= 1.0 + 0.1 * rng.uniform(size=(N // 2, 3))  # the spiral's numbers
    row = [0.0, math.inf, opts.max_position, opts.max_body_rate, opts.alpha_rcond]
    limits = np.tile(row, (N, 1))
    limits[1, 0] = 2.0 * np.abs(x0s[1, 13:]).max()  # rotor floor above its speeds
    x0s[5, 3:6] = 2.0 * x0s[5, :3] / np.linalg.norm(x0s[5, :3])  # 2 m/s outwards
    limits[5, 2] = np.linalg.norm(x0s[5, :3]) + 0.01  # so it leaves this ball part way
    limits[17, 4] = 0.999  # alpha is not that well conditioned
    lanes, batch = _both(plant, controller, x0s, (0.0, 0.3), opts, limits=limits, cps=cps)
    _assert_same(lanes, batch)
    status = [STATUSES[s] for s in lanes["status"]]
    assert status[1] == status[17] == "alpha_singular"
    assert status[2] == "non_finite"
    assert status[5] == "divergence"
    assert status.count("completed") == N - 4
    steps = lanes["stats"][:, 0]
    assert steps[1] == steps[2] == 0  # stopped at t0: masked from the first step
    assert 0 < steps[5] < steps[0] == fixed_step_count(0.0, 0.3, 1e-3)  # stopped part way
    assert lanes["count"][5] < lanes["count"][0]  # not saved after its stop


@pytest.mark.slow  # compiles the lanes entry
def test_lanes_equal_batch_open_loop_per_run_airframes(rng):
    """Zero torque, a partial block only, each run with its own airframe (mass, inertia)."""
    base = preset("paper")
    kernels = compile_model(QuaternionModel(base))
    n = 5
    airframes = [
        eqx.tree_at(lambda a: (a.mass, a.inertia), base, (base.mass * f, base.inertia * f))
        for f in rng.uniform(0.8, 1.2, size=n)
    ]
    ps = np.stack([kernels.parameters(af) for af in airframes])
    x0s = np.zeros((n, 16))
    x0s[:, 6] = 1.0
    x0s[:, 10:13] = rng.normal(size=(n, 3))
    x0s[:, 13:] = rng.uniform(300.0, 400.0, size=(n, 3))
    opts = SimulationOptions(solver="rk4", dt=1e-3)
    lanes, batch = _both(QuaternionModel(base), None, x0s, (0.0, 0.2), opts, ps=ps)
    _assert_same(lanes, batch)
    assert (lanes["status"] == 0).all()


@pytest.mark.slow  # compiles the lanes entry
def test_lanes_equal_batch_across_a_switch_and_at_max_steps(rng):
    """Relaxed hover (u = w, not decoupled) across a reference switch between grid points
    (the grid's steps onto it), then the same runs stopped by max_steps."""
    plant, controller, x0 = load_scenario("relaxed-hover-move").build()
    switched = Switched(SetPoint(np.zeros(3)), SetPoint(np.full(3, 0.5)), 0.1005)
    controller = eqx.tree_at(lambda c: c.reference, controller, switched)
    span = (0.0, 0.3)
    jumps = closed_loop_jumps([controller], *span)
    steps = len(fixed_step_grid(*span, 1e-3, jumps)) - 1
    assert len(jumps) == 1 and steps == 302  # 300 uniform steps, split at the switch
    x0s = np.tile(x0, (N, 1))
    x0s[:, 3:6] += rng.normal(scale=0.1, size=(N, 3))
    opts = SimulationOptions(solver="rk4", dt=1e-3)
    lanes, batch = _both(plant, controller, x0s, span, opts)
    _assert_same(lanes, batch)
    assert (lanes["status"] == 0).all() and (lanes["stats"][:, 0] == steps).all()
    opts = SimulationOptions(solver="rk4", dt=1e-3, max_steps=40)
    lanes, batch = _both(plant, controller, x0s, span, opts)
    _assert_same(lanes, batch)
    assert all(STATUSES[s] == "max_steps" for s in lanes["status"])
    assert (lanes["stats"][:, 0] == 40).all()


def test_lanes_refuse_adaptive_steps(h2_spiral):
    plant, controller, x0 = h2_spiral
    with pytest.raises(ValueError, match="lanes"):
        _both(plant, controller, x0[None], (0.0, 0.01), SimulationOptions(solver="tsit5"))
