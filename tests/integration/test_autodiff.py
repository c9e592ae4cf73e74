"""Autodiff checked against exact and finite-difference forms (moved out of tests/unit, whose
tests compile nothing heavy): the models' input map g = dF/du for every preset and convention,
and the references' derivatives, which the laws read as their jets."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tests.helpers import CONVENTIONS, random_state, random_torques
from trirotor import PRESETS, EulerModel, QuaternionModel, preset, quaternion_state_from_euler_state
from trirotor.control import Circle, SetPoint, Spiral, Switched


@pytest.mark.matrix
@pytest.mark.parametrize("name", sorted(PRESETS))
@pytest.mark.parametrize(("reaction", "rotor_drag"), CONVENTIONS)
def test_f_and_g_are_exact(name, reaction, rotor_drag, rng):
    """F(x, u) = f(x) + g(x) u and g = dF/du, by autodiff, both state forms."""
    af = preset(name)
    for Model in (EulerModel, QuaternionModel):
        model = Model(af, reaction=reaction, rotor_drag=rotor_drag)
        F = eqx.filter_jit(model.F)
        dF_du = eqx.filter_jit(lambda m, x, u: jax.jacfwd(m.F, argnums=1)(x, u))
        for _ in range(5):
            xe = jnp.asarray(random_state(rng, af, "euler"))
            x = xe if Model is EulerModel else quaternion_state_from_euler_state(xe)
            u = jnp.asarray(random_torques(rng, af))
            f, g = model.affine(x)
            assert g.shape == (model.n_states, af.n_rotors)
            np.testing.assert_allclose(
                np.asarray(F(x, u)), np.asarray(f + g @ u), rtol=1e-14, atol=1e-12
            )
            np.testing.assert_allclose(
                np.asarray(dF_du(model, x, u)), np.asarray(g), rtol=1e-12, atol=1e-12
            )
            # affine: F is linear in u (second derivative zero), checked at two other inputs
            u2 = 3.0 * u + 1e-3
            np.testing.assert_allclose(
                np.asarray(dF_du(model, x, u2)), np.asarray(g), rtol=1e-12, atol=1e-12
            )


@pytest.mark.parametrize(
    "ref",
    [
        Spiral([0.0, 0.0, 0.0]),
        Circle([0.0, 1.0, 0.0], 0.5, 0.7),
        Switched(
            SetPoint([0.0, 0.0, 0.0]), SetPoint([20.0, 25.0, 30.0]), 50.0, shaping="minimum_jerk"
        ),
    ],
)
def test_autodiff_derivatives_match_finite_differences(ref):
    # compiled: eagerly, each primitive of the nested jvps would be dispatched (and compiled)
    # one at a time
    d1 = jax.jit(jax.jacfwd(ref))
    d3 = jax.jit(jax.jacfwd(jax.jacfwd(d1)))
    ref = jax.jit(lambda t, ref=ref: ref(t))
    for t in (3.0, 51.3, 57.0):
        h = 1e-3
        fd3 = (ref(t + 2 * h) - 2 * ref(t + h) + 2 * ref(t - h) - ref(t - 2 * h)) / (2 * h**3)
        np.testing.assert_allclose(np.asarray(d3(t)), np.asarray(fd3), rtol=1e-4, atol=1e-6)
        fd1 = (ref(t + h) - ref(t - h)) / (2 * h)
        np.testing.assert_allclose(np.asarray(d1(t)), np.asarray(fd1), rtol=1e-5, atol=1e-8)
