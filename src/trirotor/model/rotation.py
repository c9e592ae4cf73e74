"""Attitude kinematics: ZYX Euler angles (paper Eq. 6-8) and quaternions (Eq. 16-20).

Each function takes the array namespace ``xp`` (``jax.numpy`` by default, or
:data:`trirotor.model.algebra.sym` to trace it into sympy), so the conventions are written once for
the JAX models, the control laws and the generated kernels.

Quaternions are scalar first, e = (e0, e1, e2, e3) = (w, x, y, z) as in the paper. Every rotation
matrix maps body-frame components to inertial-frame components (paper Eq. 7: omega_0 = R omega_r).
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
from jaxtyping import Array, Float

__all__ = [
    "body_rate_matrix",
    "euler_from_quaternion",
    "euler_rate_matrix",
    "quaternion_from_euler",
    "quaternion_rate_matrix",
    "rotation_matrix_from_euler",
    "rotation_matrix_from_quaternion",
    "skew",
]


def skew(v: Float[Array, 3], xp: Any = jnp) -> Float[Array, "3 3"]:
    """The matrix [v]x with [v]x w = v x w."""
    x, y, z = v
    return xp.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_matrix_from_euler(eta: Float[Array, 3], xp: Any = jnp) -> Float[Array, "3 3"]:
    """R = Rz(psi) Ry(theta) Rx(phi) for eta = (phi, theta, psi), paper Eq. 6."""
    phi, theta, psi = eta
    cf, sf = xp.cos(phi), xp.sin(phi)
    ct, st = xp.cos(theta), xp.sin(theta)
    cp, sp = xp.cos(psi), xp.sin(psi)
    return xp.array(
        [
            [cp * ct, -cf * sp + cp * sf * st, sf * sp + cf * cp * st],
            [ct * sp, cf * cp + sf * sp * st, -cp * sf + cf * sp * st],
            [-st, ct * sf, cf * ct],
        ]
    )


def body_rate_matrix(eta: Float[Array, 3], xp: Any = jnp) -> Float[Array, "3 3"]:
    """T(phi, theta) with omega_r = T eta_dot (body angular velocity), paper Eq. 8."""
    phi, theta = eta[0], eta[1]
    cf, sf = xp.cos(phi), xp.sin(phi)
    ct, st = xp.cos(theta), xp.sin(theta)
    return xp.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])


def euler_rate_matrix(eta: Float[Array, 3], xp: Any = jnp) -> Float[Array, "3 3"]:
    """T(phi, theta)^-1, so eta_dot = T^-1 omega_r; singular at cos(theta) = 0."""
    phi, theta = eta[0], eta[1]
    cf, sf = xp.cos(phi), xp.sin(phi)
    ct, tt = xp.cos(theta), xp.tan(theta)
    return xp.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def rotation_matrix_from_quaternion(e: Float[Array, 4], xp: Any = jnp) -> Float[Array, "3 3"]:
    """Rotation matrix of e / |e| (scalar first), body to inertial.

    Written in the homogeneous form R = I + 2 (e0 [v]x + [v]x^2) / |e|^2, so a quaternion that
    has drifted off the unit sphere still gives an orthogonal matrix.
    """
    e0, v = e[0], e[1:]
    V = skew(v, xp)
    return xp.eye(3) + 2.0 * (e0 * V + V @ V) / xp.dot(e, e)


def quaternion_rate_matrix(e: Float[Array, 4], xp: Any = jnp) -> Float[Array, "4 3"]:
    """E(e) with e_dot = E(e) omega_r / 2 on the unit sphere, the 4x3 block of paper Eq. 20."""
    e0, e1, e2, e3 = e
    return xp.array([[-e1, -e2, -e3], [e0, -e3, e2], [e3, e0, -e1], [-e2, e1, e0]])


def quaternion_from_euler(eta: Float[Array, 3], xp: Any = jnp) -> Float[Array, 4]:
    """Unit quaternion (scalar first) of the ZYX Euler angles eta = (phi, theta, psi)."""
    half = 0.5 * eta
    cf, sf = xp.cos(half[0]), xp.sin(half[0])
    ct, st = xp.cos(half[1]), xp.sin(half[1])
    cp, sp = xp.cos(half[2]), xp.sin(half[2])
    return xp.array(
        [
            cp * ct * cf + sp * st * sf,
            cp * ct * sf - sp * st * cf,
            cp * st * cf + sp * ct * sf,
            sp * ct * cf - cp * st * sf,
        ]
    )


def euler_from_quaternion(e: Float[Array, 4], xp: Any = jnp) -> Float[Array, 3]:
    """ZYX Euler angles (phi, theta, psi) of e / |e|, theta in [-pi/2, pi/2].

    Written in the homogeneous form (as :func:`rotation_matrix_from_quaternion`), exact for any
    |e| > 0 without normalising: atan2 ignores the common factor |e|^2 of its arguments.
    """
    w, x, y, z = e
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    phi = xp.arctan2(2.0 * (w * x + y * z), ww - xx - yy + zz)
    theta = xp.arcsin(xp.clip(2.0 * (w * y - z * x) / (ww + xx + yy + zz), -1.0, 1.0))
    psi = xp.arctan2(2.0 * (w * z + x * y), ww + xx - yy - zz)
    return xp.array([phi, theta, psi])
