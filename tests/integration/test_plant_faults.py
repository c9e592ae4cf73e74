"""Plant faults (trirotor.model.faults): the degraded plant's generalized forces against an
independent Newton-Euler balance, and the phases a run goes through.

The balance is written here from the airframe's numbers alone (numpy): the force sum_j R a_j F_j
- m g e_z, the rate of total angular momentum (the moments of the thrusts, the body drag and the
rotors' aerodynamic drag), and each rotor's spin balance J_p s_dot = tau - D_p s (absolute drag);
a lost propeller leaves its rotor out of the thrust and drag sums, a loss of effectiveness scales
its thrust coefficient.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tests.helpers import random_state, random_torques
from trirotor import LossOfEffectiveness, PropellerLost, QuaternionModel, preset
from trirotor.model.faults import faulted_plant
from trirotor.model.rotation import rotation_matrix_from_quaternion

T_F = 0.25


def _balance(airframe, x, u, k):
    """(xi_ddot, dL/dt, s_dot) from Newton-Euler with thrust coefficients k and rotor drags in
    ``airframe``'s rotors as given; L the total angular momentum about the inertial origin."""
    m, g = float(airframe.mass), float(airframe.gravity)
    a = np.asarray(airframe.axes)
    r = np.asarray(airframe.positions)
    h = np.asarray(airframe.handedness)
    Dp = np.asarray(airframe.rotor_drags)
    Jp = np.asarray(airframe.spin_inertias)
    xi, R, omega, Omega = (
        x[0:3],
        np.asarray(rotation_matrix_from_quaternion(x[6:10])),
        x[10:13],
        x[13:],
    )
    thrust = h * k * Omega * np.abs(Omega)
    s = Omega + a @ omega
    force = R @ (a.T @ thrust) - m * g * np.array([0.0, 0.0, 1.0])
    moment = np.cross(r, a).T @ thrust - np.asarray(airframe.body_drag) @ omega - a.T @ (Dp * s)
    return force / m, np.cross(xi, force) + R @ moment, (u - Dp * s) / Jp


def _field(model, plant, t, x, u):
    """(xi_ddot, dL/dt, s_dot) of the plant's vector field at time t."""
    dx = np.asarray(plant.F(jnp.asarray(t), jnp.asarray(x), jnp.asarray(u)))
    dL = jax.jvp(model.angular_momentum, (jnp.asarray(x),), (jnp.asarray(dx),))[1]
    a = np.asarray(model.airframe.axes)
    return dx[3:6], np.asarray(dL), dx[13:] + a @ dx[10:13]


def _assert_close(got, want):
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-12 * np.abs(w).max())


@pytest.mark.parametrize("name", ["quadrotor", "paper"])
def test_degraded_plant_obeys_newton_euler(name, rng):
    """Rotor 1's propeller lost and rotor 2 at 40 % thrust from T_F: rotor 1 gives exactly zero
    thrust and drag (its hub spins up by tau_1 / J_p alone), rotor 2's thrust is scaled; before
    T_F the field is the intact vehicle's, bit for bit."""
    model = QuaternionModel(preset(name))
    af = model.airframe
    plant = faulted_plant(model, [PropellerLost(1, T_F), LossOfEffectiveness(2, T_F, 0.4)])
    k = np.asarray(af.thrust_coefficients)
    k_after = k * np.r_[0.0, 0.4, np.ones(af.n_rotors - 2)]
    Dp_after = np.asarray(af.rotor_drags) * np.r_[0.0, np.ones(af.n_rotors - 1)]
    after = plant.degraded.airframe
    np.testing.assert_array_equal(np.asarray(after.rotor_drags), Dp_after)
    for _ in range(5):
        x = random_state(rng, af)
        x[6:10] /= np.linalg.norm(x[6:10])  # the balance takes R orthonormal
        u = random_torques(rng, af)
        intact = np.asarray(model.F(jnp.asarray(x), jnp.asarray(u)))
        before = np.asarray(plant.F(jnp.asarray(np.nextafter(T_F, 0.0)), jnp.asarray(x), u))
        np.testing.assert_array_equal(before, intact)
        _assert_close(_field(model, plant, 0.0, x, u), _balance(af, x, u, k))
        got = _field(model, plant, T_F, x, u)
        _assert_close(got, _balance(after, x, u, k_after))
        np.testing.assert_allclose(got[2][0], u[0] / float(af.spin_inertias[0]), rtol=1e-12)


def test_faults_compose_in_time_order():
    """Faults given in any order take effect at their times; two at one time share a phase;
    the degraded vehicle is an ordinary model after all of them."""
    model = QuaternionModel(preset("quadrotor"))
    k = float(model.airframe.thrust_coefficients[0])
    plant = faulted_plant(
        model,
        [PropellerLost(1, 2.0), LossOfEffectiveness(1, 1.0, 0.5), LossOfEffectiveness(3, 1.0, 0.8)],
    )
    np.testing.assert_array_equal(np.asarray(plant.times), [1.0, 2.0])
    ks = [np.asarray(m.airframe.thrust_coefficients) for m in plant.models]
    np.testing.assert_allclose(ks[0], k)
    np.testing.assert_allclose(ks[1], [0.5 * k, k, 0.8 * k, k], rtol=1e-15)
    np.testing.assert_allclose(ks[2], [0.0, k, 0.8 * k, k], rtol=1e-15)
    assert isinstance(plant.degraded, QuaternionModel) and plant.model is model
    assert faulted_plant(model).models == (model,)
