"""Physics invariants along trajectories: angular momentum, energy, |e| = 1 (Euler vs quaternion
trajectories: tests/twins/test_models.py)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tests.conftest import integrate, smooth_torques, without_thrust
from tests.helpers import spinning_start
from trirotor import (
    QuaternionModel,
    preset,
    quaternion_state_from_euler_state,
)
from trirotor.model.rotation import (
    rotation_matrix_from_quaternion,
)


def free_vehicle(name="paper"):
    """The preset with gravity, thrust and every drag removed: a free body with spinning rotors."""
    af = without_thrust(preset(name), drag=False)
    return dataclasses.replace(af, gravity=jnp.asarray(0.0), body_drag=jnp.zeros((3, 3)))


@pytest.mark.parametrize("rotor_drag", ["absolute", "relative"])
def test_angular_momentum_conserved_in_physical_convention(rotor_drag):
    af = free_vehicle()
    model = QuaternionModel(af, rotor_drag=rotor_drag)
    u = smooth_torques(1, 3, mean=0.0, amplitude=2e-3)
    _, x0 = spinning_start(af)
    _, xs = integrate(lambda t, x: model.F(x, u(t)), x0, 3.0)
    H = np.asarray(jax.vmap(model.angular_momentum)(jnp.asarray(xs)))
    drift = np.abs(H - H[0]).max() / np.linalg.norm(H[0])
    assert drift < 1e-10
    # the torques did real work on the rotors, so the check was not vacuous
    assert np.abs(xs[:, 13:] - xs[0, 13:]).max() > 100.0


def test_paper_convention_drifts_by_the_double_counted_reaction():
    """Eq. 2 adds -tau to the body moment: dH/dt = -R A tau, which the test integrates."""
    af = free_vehicle()
    model = QuaternionModel(af, reaction="paper")
    A = af.axes.T
    u = smooth_torques(2, 3, mean=1e-3, amplitude=2e-3)

    def augmented(t, y):
        x = y[:16]
        R = rotation_matrix_from_quaternion(x[6:10])
        return jnp.concatenate([model.F(x, u(t)), -R @ (A @ u(t))])

    _, x0 = spinning_start(af)
    _, ys = integrate(augmented, jnp.concatenate([x0, jnp.zeros(3)]), 3.0)
    H = np.asarray(jax.vmap(model.angular_momentum)(jnp.asarray(ys[:, :16])))
    predicted = ys[:, 16:]
    H0 = np.linalg.norm(H[0])
    assert np.abs(predicted).max() > 0.1 * H0  # a real, large drift ...
    np.testing.assert_allclose(H - H[0], predicted, rtol=0.0, atol=1e-9 * H0)  # ... as predicted


def test_energy_balance_along_a_trajectory():
    """d/dt (K + U) = sum tau_i Omega_i + thrust power - drag dissipation (physical convention)."""
    af = preset("paper")
    model = QuaternionModel(af)
    A, P = af.axes.T, af.positions
    hover_torque = float(af.rotor_drags[0]) * 1942.0
    u = smooth_torques(3, 3, mean=hover_torque, amplitude=0.3 * hover_torque)

    def power(x, tau):
        _, xi_dot, R, omega, Omega = model._unpack(x)
        F = model.thrusts(Omega)
        s = model.spin_rates(omega, Omega)
        point_velocity = R.T @ xi_dot + jnp.cross(omega, P)  # body-frame velocity at rotor i
        thrust_power = jnp.sum(F * jnp.einsum("ij,ij->i", A.T, point_velocity))
        dissipation = omega @ af.body_drag @ omega + jnp.sum(af.rotor_drags * s**2)
        return tau @ Omega + thrust_power - dissipation

    def augmented(t, y):
        x = y[:16]
        return jnp.concatenate([model.F(x, u(t)), power(x, u(t))[None]])

    _, x0 = spinning_start(af)
    _, ys = integrate(augmented, jnp.concatenate([x0, jnp.zeros(1)]), 2.0)
    E = np.asarray(
        jax.vmap(lambda x: model.kinetic_energy(x) + model.potential_energy(x))(ys[:, :16])
    )
    work = ys[:, 16]
    assert np.abs(E - E[0]).max() > 0.1  # energy really changes
    np.testing.assert_allclose(E - E[0], work, rtol=0.0, atol=1e-8)


@pytest.mark.parametrize("reaction", ["physical", "paper"])
def test_pointwise_energy_rate(reaction, rng):
    """grad(K + U) . F equals the power balance; Eq. 2's extra torque adds -tau . A^T omega."""
    af = preset("hexarotor")
    model = QuaternionModel(af, reaction=reaction)
    A, P = af.axes.T, af.positions
    energy = lambda x: model.kinetic_energy(x) + model.potential_energy(x)  # noqa: E731
    energy_rate = jax.jit(lambda x, tau: jax.jvp(energy, (x,), (model.F(x, tau),))[1])
    for _ in range(10):
        xe = jnp.asarray(
            np.concatenate([rng.normal(size=9), rng.normal(size=3), rng.uniform(300, 700, 6)])
        )
        x = quaternion_state_from_euler_state(xe)
        tau = jnp.asarray(rng.normal(size=6) * 0.05)
        rate = energy_rate(x, tau)
        _, xi_dot, R, omega, Omega = model._unpack(x)
        F = model.thrusts(Omega)
        s = model.spin_rates(omega, Omega)
        v = R.T @ xi_dot + jnp.cross(omega, P)
        expected = (
            tau @ Omega
            + jnp.sum(F * jnp.einsum("ij,ij->i", A.T, v))
            - omega @ af.body_drag @ omega
            - jnp.sum(af.rotor_drags * s**2)
        )
        if reaction == "paper":
            expected = expected - tau @ (A.T @ omega)
        np.testing.assert_allclose(float(rate), float(expected), rtol=1e-11, atol=1e-11)


def test_quaternion_norm_stays_one_and_is_restored():
    af = preset("paper")
    model = QuaternionModel(af)
    hover_torque = float(af.rotor_drags[0]) * 1942.0
    u = smooth_torques(5, 3, mean=hover_torque, amplitude=0.5 * hover_torque)
    _, x0 = spinning_start(af)
    _, xs = integrate(lambda t, x: model.F(x, u(t)), x0, 10.0)
    norm = np.linalg.norm(xs[:, 6:10], axis=1)
    assert np.abs(norm - 1.0).max() < 1e-9
    # Eq. 20's term -(|e|^2 - 1) e pulls an off-norm quaternion back: |e|^2 - 1 ~ exp(-2t)
    off = x0.at[6:10].multiply(1.05)
    _, xs = integrate(lambda t, x: model.F(x, u(t)), off, 10.0, rtol=1e-9, atol=1e-9)
    norm = np.linalg.norm(xs[:, 6:10], axis=1)
    assert abs(norm[0] - 1.05) < 1e-12 and abs(norm[-1] - 1.0) < 1e-7
