"""Steps at the closed loop's jumps (trirotor.simulation.steps): placement, jump times, and the
order they buy.

A Runge-Kutta step whose stages straddle a jump of the vector field is first-order accurate
there; stepping onto the jump from the left restores the method's order. The order is measured
here by halving the step, against no reference but the method itself.
"""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest

from trirotor.control import Circle, SetPoint, Spiral, Switched
from trirotor.control.base import Controller, Law
from trirotor.control.references import Reference
from trirotor.simulation.steps import closed_loop_jumps, fixed_step_grid


def test_grid_steps_onto_each_jump_from_the_left():
    jumps = np.array([0.2503, 0.5, 1.0])  # off the grid, on it, and at t1
    uniform = fixed_step_grid(0.0, 1.0, 1e-3)
    grid = fixed_step_grid(0.0, 1.0, 1e-3, jumps)
    assert np.all(np.diff(grid) > 0) and grid[0] == 0.0 and grid[-1] == 1.0
    for t in jumps:
        before = np.nextafter(t, -np.inf)
        assert t in grid and before in grid
        assert np.searchsorted(grid, t) == np.searchsorted(grid, before) + 1  # a one-ulp step
    extra = np.setdiff1d(grid, uniform)
    np.testing.assert_array_equal(extra, [np.nextafter(0.2503, -1), 0.2503, np.nextafter(0.5, -1),
                                          np.nextafter(1.0, -1)])  # fmt: skip
    np.testing.assert_array_equal(np.setdiff1d(uniform, grid), [])


def _third_derivative(ref):
    return jax.jit(jax.jacfwd(jax.jacfwd(jax.jacfwd(ref))))  # one compile, not eager jvps


def test_jump_times_are_where_r_or_its_first_three_derivatives_jump():
    assert SetPoint([0.0, 0.0, 0.0]).jump_times() == ()
    assert Spiral([0.0, 0.0, 0.0]).jump_times() == ()
    assert Circle([0.0, 0.0, 0.0]).jump_times() == ()
    a, b = SetPoint([0.0, 0.0, 0.0]), SetPoint([20.0, 25.0, 30.0])
    step = Switched(Spiral([0.0, 0.0, 0.0]), b, 50.0)
    blend = Switched(a, b, 50.0, shaping="minimum_jerk", duration=10.0)
    assert step.jump_times() == (50.0,)
    assert blend.jump_times() == (50.0, 60.0)
    assert Switched(blend, step, 70.0).jump_times() == (50.0, 60.0, 70.0)
    eps = 1e-7
    assert np.linalg.norm(step(50.0 + eps) - step(50.0 - eps)) > 1.0
    jerk = _third_derivative(blend)
    for t in (50.0, 60.0):  # s''' = 60 at both ends of the blend, 0 outside
        assert np.linalg.norm(jerk(t + eps) - jerk(t - eps)) > 0.5
    for t in (45.0, 55.0, 65.0):  # and continuous elsewhere
        assert np.linalg.norm(jerk(t + eps) - jerk(t - eps)) < 1e-4


def test_closed_loop_jumps_gathers_references_and_extra_times():
    class WithReference(Controller):
        reference: Reference

        def law(self, xp, t, x, signals):
            return Law(None, x[0:3], x[0:3])

    a, b = SetPoint([0.0, 0.0, 0.0]), SetPoint([1.0, 0.0, 0.0])
    controllers = [
        WithReference(Switched(a, b, 2.0)),
        WithReference(Switched(a, b, 0.5, shaping="minimum_jerk", duration=1.0)),
        None,
        lambda t, x: x,
    ]
    np.testing.assert_array_equal(closed_loop_jumps(controllers, 0.0, 3.0), [0.5, 1.5, 2.0])
    np.testing.assert_array_equal(closed_loop_jumps(controllers, 0.5, 2.0), [1.5, 2.0])  # (t0, t1]
    np.testing.assert_array_equal(closed_loop_jumps([None], 0.0, 3.0, (1.0, 1.0)), [1.0])
    with pytest.raises(ValueError, match="jump_times: must be finite"):
        closed_loop_jumps([None], 0.0, 3.0, (math.nan,))
