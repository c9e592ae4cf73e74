"""Position references r(t) and their derivatives r', r'', r''' as numba kernels.

Output zeroing needs r up to the relative degree 3 of the position output (paper Eq. 35); the JAX
references (:mod:`trirotor.control.references`) get them by autodiff, these kernels in closed
form. A reference is encoded in a float64 vector of :data:`REFERENCE_SIZE` entries
(:func:`encode_reference`): a base block ``[kind, c_x, c_y, c_z, a, b, c, d]`` for SetPoint,
Circle and Spiral, and for Switched ``[kind, shaping, time, duration]`` followed by the base blocks
of ``before`` and ``after``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from trirotor.control.references import Circle, Reference, SetPoint, Spiral, Switched

__all__ = ["REFERENCE_SIZE", "encode_reference", "reference_derivatives"]

SETPOINT, CIRCLE, SPIRAL, SWITCHED = 0.0, 1.0, 2.0, 3.0
STEP, MINIMUM_JERK = 0.0, 1.0
_BASE = 8
REFERENCE_SIZE = 4 + 2 * _BASE
"""Length of an encoded reference."""


def _base_block(ref: Reference) -> list[float]:
    if isinstance(ref, SetPoint):
        return [SETPOINT, *map(float, ref.position), 0.0, 0.0, 0.0, 0.0]
    if isinstance(ref, Circle):
        return [CIRCLE, *map(float, ref.center), float(ref.radius), float(ref.frequency), 0, 0]
    if isinstance(ref, Spiral):
        return [
            SPIRAL,
            *map(float, ref.center),
            float(ref.radius),
            float(ref.frequency),
            float(ref.rho),
            float(ref.delta),
        ]
    if isinstance(ref, Switched):
        raise ValueError("reference: a Switched reference inside a Switched one is not supported")
    raise ValueError(
        f"reference: {type(ref).__name__} is not supported by the numba backend; "
        "supported: SetPoint, Circle, Spiral, Switched (of those)"
    )


def encode_reference(ref: Reference) -> np.ndarray:
    """The float64 encoding of ``ref`` read by :func:`reference_derivatives`."""
    if isinstance(ref, Switched):
        shaping = STEP if ref.shaping == "step" else MINIMUM_JERK
        head = [SWITCHED, shaping, float(ref.time), float(ref.duration)]
        out = head + _base_block(ref.before) + _base_block(ref.after)
    else:
        out = _base_block(ref) + [0.0] * (REFERENCE_SIZE - _BASE)
    return np.asarray(out, dtype=np.float64)


@njit(cache=False, error_model="numpy", _nrt=False, inline="always")
def _leibniz(out: np.ndarray, row: int, i: int, sign: float, a: tuple, c: tuple) -> None:
    """out[row + n, i] += sign (a c)^(n), n = 0..3, from the derivatives of a and c."""
    a0, a1, a2, a3 = a
    c0, c1, c2, c3 = c
    out[row, i] += sign * (a0 * c0)
    out[row + 1, i] += sign * (a1 * c0 + a0 * c1)
    out[row + 2, i] += sign * (a2 * c0 + 2.0 * a1 * c1 + a0 * c2)
    out[row + 3, i] += sign * (a3 * c0 + 3.0 * a2 * c1 + 3.0 * a1 * c2 + a0 * c3)


@njit(cache=False, error_model="numpy", _nrt=False)
def _base(t: float, rp: np.ndarray, o: int, out: np.ndarray, row: int) -> None:
    """r and its first three derivatives for the base block at rp[o:], into out[row:row + 4]."""
    kind = rp[o]
    for k in range(4):
        for i in range(3):
            out[row + k, i] = rp[o + 1 + i] if k == 0 else 0.0
    if kind == SETPOINT:
        return
    radius, f = rp[o + 4], rp[o + 5]
    W = 2.0 * math.pi * f  # r = c + A(t) [cos(W t), -sin(W t), 0]   (Eq. 44, Sec. 4.3)
    w = W * t
    C, S = math.cos(w), math.sin(w)
    cos_d = (C, -W * S, -W * W * C, W * W * W * S)
    sin_d = (S, W * C, -W * W * S, -W * W * W * C)
    if kind == CIRCLE:
        a = (radius, 0.0, 0.0, 0.0)
    else:  # Spiral, Eq. 45: A(t) = -k (2/pi) atan(rho (t - delta)) + k, k = r_o / 2
        rho, delta = rp[o + 6], rp[o + 7]
        k = radius / 2.0
        q = rho * (t - delta)
        D = 1.0 + q * q
        g = k * (2.0 / math.pi)
        a = (
            -g * math.atan(q) + k,
            -g * rho / D,
            g * 2.0 * rho * rho * q / (D * D),
            g * 2.0 * rho * rho * rho * (1.0 - 3.0 * q * q) / (D * D * D),
        )
    _leibniz(out, row, 0, 1.0, a, cos_d)
    _leibniz(out, row, 1, -1.0, a, sin_d)


@njit(cache=False, error_model="numpy", _nrt=False)
def reference_derivatives(t: float, rp: np.ndarray, out: np.ndarray) -> None:
    """r(t) and its first three derivatives into out[0:4] (out has 12 rows; 4-11 are scratch)."""
    # One call site, offsets not literal: numba compiles _base once, not per constant.
    time, duration = rp[2], rp[3]
    if rp[0] != SWITCHED:
        first, blocks, row = 0, 1, 0
    elif rp[1] == STEP:  # jnp.where(t < time, before, after): derivatives of the branch taken
        first, blocks, row = (4 if t < time else 4 + _BASE), 1, 0
    else:  # minimum jerk: before into rows 4-7, after into rows 8-11, then blended
        first, blocks, row = 4, 2, 4
    for j in range(blocks):
        _base(t, rp, first + _BASE * j, out, row + 4 * j)
    if blocks == 1:
        return
    # s(u) = 10 u^3 - 15 u^4 + 6 u^5, u = clip((t - time) / duration, 0, 1); at the ends of the
    # clip its derivative is 1/2 of the slope, as in JAX's convention for ties of max/min.
    raw = (t - time) / duration
    u = min(max(raw, 0.0), 1.0)
    if 0.0 < raw < 1.0:
        du = 1.0 / duration
    elif raw == 0.0 or raw == 1.0:
        du = 0.5 / duration
    else:
        du = 0.0
    s0 = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
    s1 = (30.0 * u * u - 60.0 * u * u * u + 30.0 * u * u * u * u) * du
    s2 = (60.0 * u - 180.0 * u * u + 120.0 * u * u * u) * du * du
    s3 = (60.0 - 360.0 * u + 360.0 * u * u) * du * du * du
    for i in range(3):  # r = (1 - s) before + s after, by Leibniz' rule
        b0, b1, b2, b3 = out[4, i], out[5, i], out[6, i], out[7, i]
        d0, d1, d2, d3 = out[8, i] - b0, out[9, i] - b1, out[10, i] - b2, out[11, i] - b3
        out[0, i] = (1.0 - s0) * b0 + s0 * out[8, i]
        out[1, i] = b1 + s0 * d1 + s1 * d0
        out[2, i] = b2 + s0 * d2 + 2.0 * s1 * d1 + s2 * d0
        out[3, i] = b3 + s0 * d3 + 3.0 * s1 * d2 + 3.0 * s2 * d1 + s3 * d0
