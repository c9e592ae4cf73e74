"""The model-free parts of the closed-loop laws as numba kernels, and their parameter layout.

A lowered controller is a kind code and one float64 vector cp
(:mod:`trirotor.simulation.fast.lowering`):
the encoded reference first (:data:`~trirotor.simulation.fast.references.REFERENCE_SIZE` entries),
then
the law's gains and set points (:func:`layout`). The parts that need the vehicle model (alpha
and beta of output zeroing) live in the generated kernel module, which calls these.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from trirotor.simulation.fast.references import REFERENCE_SIZE

__all__ = [
    "NONE",
    "OUTPUT_ZEROING",
    "RELAXED_HOVER",
    "STABILIZED_OUTPUT_ZEROING",
    "layout",
    "output_zeroing_v",
    "parameter_layout",
    "relaxed_hover_u",
    "stabilized_v",
    "yaw_frame_state",
]

NONE, OUTPUT_ZEROING, RELAXED_HOVER, STABILIZED_OUTPUT_ZEROING = 0, 1, 2, 3


def parameter_layout(kind: int, n_rotors: int, n_params: int) -> tuple:
    """Offsets in cp: (K, K rows, K columns, r*, u*, max_error, model parameters, size).

    Absent entries have offset -1. The yaw-free state r has 11 + n entries.
    """
    nr = 11 + n_rotors
    k = REFERENCE_SIZE
    if kind == OUTPUT_ZEROING:  # K (3 x 9), p of the controller's model
        return k, 3, 9, -1, -1, -1, k + 27, k + 27 + n_params
    if kind == RELAXED_HOVER:  # K (n x r), r*, u*, max_error
        rs = k + n_rotors * nr
        return k, n_rotors, nr, rs, rs + nr, rs + nr + n_rotors, -1, rs + nr + n_rotors + 1
    if kind == STABILIZED_OUTPUT_ZEROING:  # K (3 x r), r*, max_error, p of the inner model
        rs = k + 3 * nr
        return k, 3, nr, rs, -1, rs + nr, rs + nr + 1, rs + nr + 1 + n_params
    return -1, 0, 0, -1, -1, -1, -1, k


layout = njit(cache=False, _nrt=False, inline="always")(parameter_layout)
"""The same, for the kernels (inlined where it is called)."""


@njit(cache=False, error_model="numpy", _nrt=False)
def yaw_frame_state(x: np.ndarray, refd: np.ndarray, r: np.ndarray) -> tuple:
    """r = [Rz^T (xi - r), Rz^T (xi_dot - r'), phi, theta, eta_dot, Omega]; (cos psi, sin psi).

    As :func:`trirotor.control.relaxed_hover.yaw_frame_state`; refd rows 0 and 1 hold r(t) and
    r'(t).
    """
    # ZYX angles of e / |e| (rotation.euler_from_quaternion); the cosines and sines of phi and
    # psi from the atan2 arguments and cos(theta) = sqrt(1 - sin^2), not by 4 more trig calls
    norm = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
    w, qx, qy, qz = x[6] / norm, x[7] / norm, x[8] / norm, x[9] / norm
    a, b = 2.0 * (w * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy)
    st = min(max(2.0 * (w * qy - qz * qx), -1.0), 1.0)
    c_, d = 2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)
    phi, theta = math.atan2(a, b), math.asin(st)
    hf, hp = math.hypot(a, b), math.hypot(c_, d)
    cf, sf = (b / hf, a / hf) if hf > 0.0 else (1.0, 0.0)  # atan2(0, 0) = 0
    c, s = (d / hp, c_ / hp) if hp > 0.0 else (1.0, 0.0)
    ct = max(math.sqrt((1.0 - st) * (1.0 + st)), 6.123233995736766e-17)  # >= cos(asin(1))
    tt = st / ct
    wx, wy, wz = x[10], x[11], x[12]
    for j in range(2):
        ex = x[3 * j] - refd[j, 0]
        ey = x[3 * j + 1] - refd[j, 1]
        ez = x[3 * j + 2] - refd[j, 2]
        r[3 * j] = c * ex + s * ey
        r[3 * j + 1] = -s * ex + c * ey
        r[3 * j + 2] = ez
    r[6], r[7] = phi, theta
    # eta_dot = T^-1 omega_r (paper Eq. 8)
    r[8] = wx + sf * tt * wy + cf * tt * wz
    r[9] = cf * wy - sf * wz
    r[10] = sf / ct * wy + cf / ct * wz
    for i in range(13, x.shape[0]):
        r[i - 2] = x[i]
    return c, s


@njit(cache=False, error_model="numpy", _nrt=False, inline="always")
def _carrot_error(r: np.ndarray, cp: np.ndarray, rs: int, max_error: float) -> None:
    """r <- r - r*, its position part clipped to max_error metres (the "carrot")."""
    for i in range(r.shape[0]):
        r[i] -= cp[rs + i]
    norm = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    scale = min(1.0, max_error / max(norm, 1e-300))
    for i in range(3):
        r[i] *= scale


@njit(cache=False, error_model="numpy", _nrt=False, inline="always")
def relaxed_hover_u(
    x: np.ndarray, cp: np.ndarray, refd: np.ndarray, r: np.ndarray, u: np.ndarray
) -> None:
    """u = u* - K carrot(r - r*) (:class:`~trirotor.control.relaxed_hover.RelaxedHover`)."""
    n = u.shape[0]
    ko, rows, cols, rs, us, me, _, _ = layout(RELAXED_HOVER, n, 0)
    yaw_frame_state(x, refd, r)
    _carrot_error(r, cp, rs, cp[me])
    for i in range(rows):
        acc = 0.0
        for j in range(cols):
            acc += cp[ko + i * cols + j] * r[j]
        u[i] = cp[us + i] - acc


@njit(cache=False, error_model="numpy", _nrt=False, inline="always")
def stabilized_v(
    x: np.ndarray, cp: np.ndarray, refd: np.ndarray, r: np.ndarray, v: np.ndarray
) -> None:
    """v = Rz(psi) (-K carrot(r - r*)), the outer loop of StabilizedOutputZeroing."""
    n = x.shape[0] - 13
    ko, _, cols, rs, _, me, _, _ = layout(STABILIZED_OUTPUT_ZEROING, n, 0)
    c, s = yaw_frame_state(x, refd, r)
    _carrot_error(r, cp, rs, cp[me])
    v0 = v1 = v2 = 0.0
    for j in range(cols):  # rows == 3: one per output
        v0 -= cp[ko + j] * r[j]
        v1 -= cp[ko + cols + j] * r[j]
        v2 -= cp[ko + 2 * cols + j] * r[j]
    v[0] = c * v0 - s * v1
    v[1] = s * v0 + c * v1
    v[2] = v2


@njit(cache=False, error_model="numpy", _nrt=False, inline="always")
def output_zeroing_v(
    x: np.ndarray, acc: np.ndarray, cp: np.ndarray, refd: np.ndarray, v: np.ndarray
) -> None:
    """v = -K sigma, sigma = [h_i, L_f h_i, L_f^2 h_i] per output (paper Eq. 32, 37)."""
    ko = REFERENCE_SIZE
    sigma = (
        x[0] - refd[0, 0], x[3] - refd[1, 0], acc[0] - refd[2, 0],
        x[1] - refd[0, 1], x[4] - refd[1, 1], acc[1] - refd[2, 1],
        x[2] - refd[0, 2], x[5] - refd[1, 2], acc[2] - refd[2, 2],
    )  # fmt: skip
    for i in range(3):
        a = 0.0
        for j in range(9):
            a += cp[ko + 9 * i + j] * sigma[j]
        v[i] = -a
