"""Attitude kinematics checked against each other and against their definitions."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from trirotor.model.rotation import (
    body_rate_matrix,
    euler_from_quaternion,
    euler_rate_matrix,
    quaternion_from_euler,
    quaternion_rate_matrix,
    rotation_matrix_from_euler,
    rotation_matrix_from_quaternion,
    skew,
)


def random_euler(rng, n):
    return np.column_stack(
        [rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.4, 1.4, n), rng.uniform(-np.pi, np.pi, n)]
    )


def elementary(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def test_euler_matrix_is_zyx_product_and_quaternion_agrees(rng):
    for eta in random_euler(rng, 20):
        R = np.asarray(rotation_matrix_from_euler(jnp.asarray(eta)))
        expected = elementary(2, eta[2]) @ elementary(1, eta[1]) @ elementary(0, eta[0])
        np.testing.assert_allclose(R, expected, atol=1e-15)
        e = quaternion_from_euler(jnp.asarray(eta))
        np.testing.assert_allclose(float(jnp.linalg.norm(e)), 1.0, atol=1e-15)
        np.testing.assert_allclose(np.asarray(rotation_matrix_from_quaternion(e)), R, atol=1e-14)
        np.testing.assert_allclose(np.asarray(euler_from_quaternion(e)), eta, atol=1e-12)
        # a non-unit quaternion gives the rotation of its direction
        np.testing.assert_allclose(
            np.asarray(rotation_matrix_from_quaternion(1.7 * e)), R, atol=1e-14
        )


def test_body_rate_matrix_is_the_angular_velocity_of_R(rng):
    """Eq. 8 from its definition: [omega_r]x = R^T R_dot."""
    for eta in random_euler(rng, 10):
        eta_dot = rng.normal(size=3)
        R, R_dot = jax.jvp(rotation_matrix_from_euler, (jnp.asarray(eta),), (jnp.asarray(eta_dot),))
        W = np.asarray(R.T @ R_dot)
        omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
        np.testing.assert_allclose(
            np.asarray(body_rate_matrix(jnp.asarray(eta))) @ eta_dot, omega, atol=1e-12
        )
        np.testing.assert_allclose(
            np.asarray(euler_rate_matrix(jnp.asarray(eta)) @ body_rate_matrix(jnp.asarray(eta))),
            np.eye(3),
            atol=1e-12,
        )


def test_quaternion_rate_matrix_is_eq_20(rng):
    """R(e)_dot = R [omega]x when e_dot = E(e) omega / 2."""
    for eta in random_euler(rng, 10):
        e = quaternion_from_euler(jnp.asarray(eta))
        omega = jnp.asarray(rng.normal(size=3))
        e_dot = 0.5 * quaternion_rate_matrix(e) @ omega
        assert abs(float(e @ e_dot)) < 1e-15  # tangent to the unit sphere
        R, R_dot = jax.jvp(rotation_matrix_from_quaternion, (e,), (e_dot,))
        np.testing.assert_allclose(np.asarray(R_dot), np.asarray(R @ skew(omega)), atol=1e-13)


def test_tilt_is_the_angle_between_body_verticals_whatever_the_yaw(rng):
    """tilt_from_attitude against its definition: the angle between R^T e_z of the state and of
    the attitude (phi*, theta*), each R the ZYX product of elementary rotations, with a yaw of
    its own on both sides; tilt_from_hover is the same with the hover's attitude."""
    from types import SimpleNamespace

    from trirotor.control.relaxed_hover import tilt_from_attitude, tilt_from_hover

    def vertical(phi, theta, psi):
        R = elementary(2, psi) @ elementary(1, theta) @ elementary(0, phi)
        return R.T @ np.array([0.0, 0.0, 1.0])

    for eta, star in zip(random_euler(rng, 20), random_euler(rng, 20), strict=True):
        x = np.zeros(16)
        x[6:10] = np.asarray(quaternion_from_euler(jnp.asarray(eta)))
        expected = np.arccos(np.clip(vertical(*eta) @ vertical(*star), -1.0, 1.0))
        got = float(tilt_from_attitude(jnp.asarray(x), jnp.asarray(star[:2])))
        np.testing.assert_allclose(got, expected, atol=1e-7)  # arccos near 0: sqrt of 1e-15
        hover = SimpleNamespace(attitude=(float(star[0]), float(star[1])))
        assert float(tilt_from_hover(jnp.asarray(x), hover)) == got
