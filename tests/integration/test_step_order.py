"""The order that steps onto the closed loop's jumps buy (trirotor.simulation.steps), measured by
simulating, and the fixed grid against diffrax's own constant steps (moved out of
tests/unit/test_steps.py, which checks the placement itself).

A Runge-Kutta step whose stages straddle a jump of the vector field is first-order accurate
there; stepping onto the jump from the left restores the method's order. The order is measured
here by halving the step, against no reference but the method itself.
"""

from __future__ import annotations

import itertools
import math

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

from trirotor import QuaternionModel, preset
from trirotor.analysis.equilibria import find_relative_equilibrium
from trirotor.scenarios import load_scenario
from trirotor.simulation import simulate
from trirotor.simulation.steps import fixed_step_grid


def _orders(finals):
    """Observed orders of final states at halving steps: log2(e(h) / e(h/2)), e(h) the largest
    change of the first 13 states (not the rotor speeds) when h is halved."""
    errors = [float(np.abs(a - b)[:13].max()) for a, b in itertools.pairwise(finals)]
    return [math.log2(a / b) for a, b in itertools.pairwise(errors)]


@pytest.mark.parametrize("switch", [1.0, 1.0003])  # on every grid, and inside a step
def test_rk4_keeps_fourth_order_across_the_reference_switch(switch):
    """h2 output zeroing through the step to [20, 25, 30]: r and u jump at the switch."""
    scenario = load_scenario("h2-spiral").with_overrides({"reference.switch.time": switch})
    plant, controller, x0 = scenario.build()

    def final(dt):
        run = simulate(plant, controller, x0, (0.0, 2.0), saveat=[2.0], backend="numba",
                       solver="rk4", dt=dt)  # fmt: skip
        assert run.status == "completed"
        assert run.settings["jump_times"] == [switch]  # recorded with the run
        return run.x[-1]

    orders = _orders([final(dt) for dt in (4e-3, 2e-3, 1e-3, 5e-4)])
    assert all(order > 3.5 for order in orders), orders


@pytest.mark.slow
def test_user_jump_times_restore_the_order_of_a_discontinuous_controller():
    """A torque step at 0.5 s in a plain callable: first order unless its time is declared."""
    plant = QuaternionModel(preset("paper"))
    eq = find_relative_equilibrium(plant)
    u_star = jnp.asarray(eq.torques)

    def controller(t, x):
        return jnp.where(t < 0.5, u_star, 1.2 * u_star)

    def orders(**kwargs):
        def final(dt):
            run = simulate(plant, controller, eq.quaternion_state, (0.0, 1.0), saveat=[1.0],
                           solver="rk4", dt=dt, **kwargs)  # fmt: skip
            return run.x[-1]

        return _orders([final(dt) for dt in (1e-2, 5e-3, 2.5e-3)])

    assert orders(jump_times=(0.5,))[0] > 3.5
    assert orders()[0] < 1.5


@pytest.mark.parametrize(
    ("t0", "t1", "dt"), [(0.0, 1.0, 1e-3), (0.3, 2.05, 0.07), (0.0, 7.0, 1e-3)]
)
def test_grid_without_jumps_is_diffrax_constant_step_size(t0, t1, dt):
    n = math.ceil((t1 - t0) / dt) + 1
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, args: -y),
        diffrax.Euler(),
        t0=t0,
        t1=t1,
        dt0=dt,
        y0=jnp.asarray(1.0),
        saveat=diffrax.SaveAt(t0=True, steps=True),
        stepsize_controller=diffrax.ConstantStepSize(),
        max_steps=n,
    )
    ts = np.asarray(sol.ts)
    ts = ts[np.isfinite(ts)]
    grid = fixed_step_grid(t0, t1, dt)
    assert len(grid) == len(ts) and grid[-1] == ts[-1] == t1
    # the same formula, t0 + (t1 - t0) (k / N); XLA's compiled arithmetic differs by <= 2 ulp
    np.testing.assert_array_less(np.abs(grid - ts), 2.5 * np.spacing(grid))
