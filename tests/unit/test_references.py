"""References: the paper's formulas, autodiff derivatives, the switch and its shaping."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from trirotor.control import Circle, SetPoint, Spiral, Switched
from trirotor.control.references import spiral_radius


def test_spiral_is_eq_44_45():
    ref = Spiral([1.0, 2.0, 3.0], radius=0.5, frequency=0.2, rho=0.5, delta=10.0)
    for t in (0.0, 3.0, 10.0, 27.5):
        k = 0.25
        A = -k * 2 / np.pi * np.arctan(0.5 * (t - 10.0)) + k
        w = 2 * np.pi * 0.2 * t
        np.testing.assert_allclose(
            np.asarray(ref(t)), [1 + A * np.cos(w), 2 - A * np.sin(w), 3.0], rtol=1e-14
        )
    assert float(spiral_radius(10.0, 0.5, 0.5, 10.0)) == pytest.approx(0.25)  # inflection at delta
    c = Circle([0.0, 0.0, 1.0], radius=0.5, frequency=0.25)
    np.testing.assert_allclose(np.asarray(c(1.0)), [0.0, -0.5, 1.0], atol=1e-15)


def test_switch_step_and_minimum_jerk():
    a, b = SetPoint([0.0, 0.0, 0.0]), SetPoint([20.0, 25.0, 30.0])
    step = Switched(a, b, 50.0)
    np.testing.assert_array_equal(np.asarray(step(49.999)), [0, 0, 0])
    np.testing.assert_array_equal(np.asarray(step(50.0)), [20, 25, 30])
    smooth = Switched(a, b, 50.0, shaping="minimum_jerk", duration=10.0)
    np.testing.assert_allclose(np.asarray(smooth(55.0)), [10.0, 12.5, 15.0])
    # position, velocity and acceleration are continuous at both ends of the blend
    for t_edge in (50.0, 60.0):
        for order in range(3):
            fn = smooth
            for _ in range(order):
                fn = jax.jacfwd(fn)
            np.testing.assert_allclose(
                np.asarray(fn(t_edge - 1e-9)), np.asarray(fn(t_edge + 1e-9)), atol=1e-6
            )
    with pytest.raises(ValueError, match="shaping: must be"):
        Switched(a, b, 50.0, shaping="ramp")
    with pytest.raises(ValueError, match=r"duration \(s\): must be a finite number in \(0, inf\)"):
        Switched(a, b, 50.0, shaping="minimum_jerk", duration=0.0)
    assert jnp.asarray(smooth(70.0)).shape == (3,)
