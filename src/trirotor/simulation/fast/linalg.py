"""3 x 3 linear algebra for the numba kernels (scalars, no allocation).

Output zeroing of the position output solves alpha u = v - beta with the 3 x 3 decoupling matrix
alpha (paper Eq. 34) and stops where alpha loses rank, measured by sigma_min / sigma_max as the
reference simulator does with an SVD.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["rcond3", "solve3", "solve3_entries"]


@njit(cache=False, error_model="numpy", _nrt=False, inline="always")
def solve3_entries(
    a00: float,
    a01: float,
    a02: float,
    a10: float,
    a11: float,
    a12: float,
    a20: float,
    a21: float,
    a22: float,
    b0: float,
    b1: float,
    b2: float,
) -> tuple[float, float, float]:
    """A^-1 b for the 3 x 3 A = [[a00, a01, a02], ...]: Gaussian elimination with partial
    pivoting (as LAPACK getrf), on scalars (the lanes kernels call it in a loop over lanes)."""
    r0 = (a00, a01, a02, b0)
    r1 = (a10, a11, a12, b1)
    r2 = (a20, a21, a22, b2)
    # column 0: the first row of largest |a_i0| is the pivot
    if abs(r1[0]) > abs(r0[0]) and abs(r1[0]) >= abs(r2[0]):
        r0, r1 = r1, r0
    elif abs(r2[0]) > abs(r0[0]) and abs(r2[0]) > abs(r1[0]):
        r0, r2 = r2, r0
    inv = 1.0 / r0[0]
    l1, l2 = r1[0] * inv, r2[0] * inv
    r1 = (0.0, r1[1] - l1 * r0[1], r1[2] - l1 * r0[2], r1[3] - l1 * r0[3])
    r2 = (0.0, r2[1] - l2 * r0[1], r2[2] - l2 * r0[2], r2[3] - l2 * r0[3])
    if abs(r2[1]) > abs(r1[1]):
        r1, r2 = r2, r1
    l2 = r2[1] / r1[1]
    r2 = (0.0, 0.0, r2[2] - l2 * r1[2], r2[3] - l2 * r1[3])
    x2 = r2[3] / r2[2]
    x1 = (r1[3] - r1[2] * x2) / r1[1]
    return (r0[3] - r0[1] * x1 - r0[2] * x2) / r0[0], x1, x2


@njit(cache=False, error_model="numpy", _nrt=False)
def solve3(A: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """x = A^-1 b for 3 x 3 A (:func:`solve3_entries`)."""
    x[0], x[1], x[2] = solve3_entries(
        A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1], A[2, 2],
        b[0], b[1], b[2],
    )  # fmt: skip


@njit(cache=False, error_model="numpy", _nrt=False)
def rcond3(A: np.ndarray) -> float:
    """sigma_min(A) / sigma_max(A) of a 3 x 3 A (NaN if A is zero or not finite, as s[-1] / s[0]
    of ``jnp.linalg.svd`` is).

    The squared singular values l1 >= l2 >= l3 are the eigenvalues of B = A^T A, in closed form
    from the shifted matrix B - tr(B)/3 I (Smith's trigonometric method: good to eps l1 even
    where they cluster). A small l3 comes instead from l2 l3 = det(A)^2 / l1 and
    l2 + l3 = (c1 - l2 l3) / l1, c1 the sum of the squared 2 x 2 minors of A, so that sigma_min
    keeps the relative accuracy of det(A), as in an SVD.
    """
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    b00, b11, b22 = a * a + d * d + g * g, b * b + e * e + h * h, c * c + f * f + i * i
    b01, b02, b12 = a * b + d * e + g * h, a * c + d * f + g * i, b * c + e * f + h * i
    q = (b00 + b11 + b22) / 3.0
    if not math.isfinite(q):
        return math.nan
    c00, c11, c22 = b00 - q, b11 - q, b22 - q
    p = math.sqrt(
        (c00 * c00 + c11 * c11 + c22 * c22 + 2.0 * (b01 * b01 + b02 * b02 + b12 * b12)) / 6.0
    )
    if p > 0.0:
        detC = c00 * (c11 * c22 - b12 * b12) - b01 * (b01 * c22 - b12 * b02)
        detC += b02 * (b01 * b12 - c11 * b02)
        angle = math.acos(min(max(detC / (2.0 * p * p * p), -1.0), 1.0)) / 3.0
        l1 = q + 2.0 * p * math.cos(angle)
        l3 = q + 2.0 * p * math.cos(angle + 2.0 * math.pi / 3.0)
    else:
        l1 = l3 = q
    if l3 < 1e-4 * l1:
        m0, m1, m2 = e * i - f * h, d * i - f * g, d * h - e * g  # minors of row 0
        m3, m4, m5 = b * i - c * h, a * i - c * g, a * h - b * g  # of row 1
        m6, m7, m8 = b * f - c * e, a * f - c * d, a * e - b * d  # of row 2
        c1 = m0 * m0 + m1 * m1 + m2 * m2 + m3 * m3 + m4 * m4 + m5 * m5
        c1 += m6 * m6 + m7 * m7 + m8 * m8
        det = a * m0 - b * m1 + c * m2
        P = det * det / l1  # l2 l3
        S = max((c1 - P) / l1, 0.0)  # l2 + l3
        l2 = 0.5 * (S + math.sqrt(max(S * S - 4.0 * P, 0.0)))
        l3 = P / l2 if l2 > 0.0 else 0.0
    return math.sqrt(max(l3, 0.0) / l1)
