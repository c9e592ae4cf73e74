"""Plant faults on both backends: the numba run of a faulted plant against the diffrax one, the
run before the first fault against the fault-free run bit for bit, and the steps landing on the
fault times (the order they keep). The relaxed-hover scenario (paper trirotor, its LQR) shares
the kernel module of the other numba tests."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from trirotor import LossOfEffectiveness, PropellerLost
from trirotor.scenarios import load_scenario
from trirotor.simulation import simulate, simulate_ensemble

FAULTS = [LossOfEffectiveness(2, 0.23, 0.6), PropellerLost(1, 0.31)]
TIMES = [0.23, 0.31]
T1 = 0.4
# One worker runs the module (xdist_group), so its four-run module fixture runs once (~15 s).
# slow: the module fixtures compile the faulted kernels and JAX's faulted solves (~60 s)
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("plant-faults")]


@pytest.fixture(scope="module")
def hover():
    """(plant, relaxed-hover LQR, x0) of the relaxed-hover scenario."""
    return load_scenario("relaxed-hover").build()


@pytest.fixture(scope="module")
def faulted(hover):
    """The faulted run and the fault-free one stepping on the same times, on each backend."""
    plant, controller, x0 = hover
    cases = {"faulted": {"faults": FAULTS}, "intact": {"jump_times": TIMES}}
    return {
        (backend, kind): simulate(
            plant, controller, x0, (0.0, T1), saveat=41, backend=backend, **options
        )
        for backend in ("jax", "numba")
        for kind, options in cases.items()
    }


def test_faulted_run_numba_equals_jax(faulted):
    ref, fast = faulted["jax", "faulted"], faulted["numba", "faulted"]
    assert ref.status == fast.status == "completed"
    np.testing.assert_allclose(fast.t, ref.t, rtol=1e-12, atol=0)
    scale = np.abs(ref.x).max(axis=0) + 1e-3
    assert np.max(np.abs(fast.x - ref.x) / scale) < 1e-9
    assert fast.settings == {**ref.settings, "backend": "numba"}
    assert ref.settings["jump_times"] == TIMES
    assert ref.settings["faults"][1] == {"fault": "PropellerLost", "rotor": 1, "time": 0.31}


@pytest.mark.parametrize("backend", ["jax", "numba"])
def test_before_the_first_fault_the_run_is_the_fault_free_one(faulted, backend):
    run, intact = faulted[backend, "faulted"], faulted[backend, "intact"]
    np.testing.assert_array_equal(run.t, intact.t)
    before = run.t < TIMES[0]
    np.testing.assert_array_equal(run.x[before], intact.x[before])
    np.testing.assert_array_equal(run.u[before], intact.u[before])
    after = run.t > TIMES[1] + 0.05
    assert np.all(np.abs(run.x[after, 0:3] - intact.x[after, 0:3]).max(axis=1) > 1e-4)


def test_rk4_keeps_fourth_order_across_the_faults(hover):
    """Fault times inside steps of every size: stepping onto them keeps RK4's order (a step
    across a jump of the field is first-order accurate)."""
    plant, controller, x0 = hover
    faults = [LossOfEffectiveness(2, 0.2303, 0.6), PropellerLost(1, 0.3107)]

    def final(dt):
        run = simulate(plant, controller, x0, (0.0, T1), saveat=[T1], backend="numba",
                       solver="rk4", dt=dt, faults=faults)  # fmt: skip
        assert run.status == "completed"
        return run.x[-1]

    finals = [final(dt) for dt in (4e-3, 2e-3, 1e-3, 5e-4)]
    errors = [float(np.abs(a - b)[:13].max()) for a, b in itertools.pairwise(finals)]
    orders = [math.log2(a / b) for a, b in itertools.pairwise(errors)]
    assert all(order > 3.5 for order in orders), orders


ENSEMBLE_FAULTS = [[PropellerLost(1, 0.21)], [PropellerLost(1, 0.27)]]


def _ensemble(hover, backend):
    plant, controller, x0 = hover
    return simulate_ensemble([plant] * 2, [controller] * 2, [x0] * 2, (0.0, T1), saveat=41,
                             backend=backend, faults=ENSEMBLE_FAULTS)  # fmt: skip


@pytest.fixture(scope="module")
def ensemble(hover):
    """A Monte Carlo over the fault time on numba: run i fails at its own time."""
    return _ensemble(hover, "numba")


def test_ensemble_runs_have_their_own_fault_times(hover, ensemble):
    """Run i of an ensemble fails at its own time and steps on all the runs' fault times."""
    plant, controller, x0 = hover
    for run, fault in zip(ensemble, ENSEMBLE_FAULTS, strict=True):
        single = simulate(plant, controller, x0, (0.0, T1), saveat=41, backend="numba",
                          faults=fault, jump_times=[0.21, 0.27])  # fmt: skip
        np.testing.assert_array_equal(run.x, single.x)
        assert run.settings["faults"] == single.settings["faults"]
    assert np.abs(ensemble[0].x[-1] - ensemble[1].x[-1]).max() > 1e-3


@pytest.mark.slow  # compiles JAX's vmapped ensemble solve (15 s here, the machine shared)
def test_ensemble_with_fault_times_numba_equals_jax(hover, ensemble):
    """The fault times are leaves of JAX's vmapped solve: per run, as on numba."""
    for run, ref in zip(ensemble, _ensemble(hover, "jax"), strict=True):
        scale = np.abs(ref.x).max(axis=0) + 1e-3
        assert np.max(np.abs(run.x - ref.x) / scale) < 1e-9
        assert run.settings == {**ref.settings, "backend": "numba"}
