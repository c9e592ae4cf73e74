"""Explicit Runge-Kutta tableaus and their dense output, as the reference simulator uses them.

The coefficients are the float64 values of diffrax's (``Tsit5``, ``Dopri5``) and of the classic
RK4 of :mod:`trirotor.simulation`, so a fixed-step run here takes the same steps as there. Each
method saves at requested times with its own interpolant: cubic Hermite on the first and last
stage for RK4 (diffrax's ``ThirdOrderHermitePolynomialInterpolation.from_k``), the fourth-order
polynomial through the midpoint for Dormand-Prince 5(4) and Tsitouras' quintic for Tsit5.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["METHODS", "Method", "interpolate"]

RK4, DOPRI5, TSIT5 = 0, 1, 2


@dataclass(frozen=True)
class Method:
    """A tableau: a (s x s, strictly lower), b, b_error (b - b_hat), c; FSAL; order."""

    code: int
    a: np.ndarray
    b: np.ndarray
    b_error: np.ndarray
    c: np.ndarray
    fsal: bool
    order: int


def _lower(rows: list[list[float]]) -> np.ndarray:
    s = len(rows) + 1
    a = np.zeros((s, s))
    for i, row in enumerate(rows, start=1):
        a[i, : len(row)] = row
    return a


_TSIT5_B = [
    0.09646076681806523, 0.01, 0.4798896504144996, 1.379008574103742, -3.290069515436081,
    2.324710524099774,
]  # fmt: skip
_DOPRI5_B = [
    0.09114583333333333, 0.0, 0.44923629829290207, 0.6510416666666666, -0.322376179245283,
    0.13095238095238096,
]  # fmt: skip

# fmt: off
METHODS: dict[str, Method] = {
    "rk4": Method(
        code=RK4,
        a=_lower([[0.5], [0.0, 0.5], [0.0, 0.0, 1.0]]),
        b=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
        b_error=np.zeros(4),
        c=np.array([0.0, 0.5, 0.5, 1.0]),
        fsal=False,
        order=4,
    ),
    "dopri5": Method(
        code=DOPRI5,
        a=_lower(
            [
                [0.2],
                [0.075, 0.225],
                [0.9777777777777777, -3.7333333333333334, 3.5555555555555554],
                [2.9525986892242035, -11.595793324188385, 9.822892851699436, -0.2908093278463649],
                [
                    2.8462752525252526,
                    -10.757575757575758,
                    8.906422717743473,
                    0.2784090909090909,
                    -0.2735313036020583,
                ],
                _DOPRI5_B,
            ]
        ),
        b=np.array([*_DOPRI5_B, 0.0]),
        b_error=np.array(
            [
                0.0008217592592592582,
                0.0,
                -0.002835180193670739,
                0.024652777777777746,
                -0.03390919811320753,
                0.02793650793650794,
                -0.016666666666666666,
            ]
        ),
        c=np.array([0.0, 0.2, 0.3, 0.8, 0.8888888888888888, 1.0, 1.0]),
        fsal=True,
        order=5,
    ),
    "tsit5": Method(
        code=TSIT5,
        a=_lower(
            [
                [0.161],
                [-0.008480655492356989, 0.335480655492357],
                [2.8971530571054935, -6.359448489975075, 4.3622954328695815],
                [5.325864828439257, -11.748883564062828, 7.4955393428898365, -0.09249506636175525],
                [
                    5.86145544294642,
                    -12.92096931784711,
                    8.159367898576159,
                    -0.071584973281401,
                    -0.028269050394068383,
                ],
                _TSIT5_B,
            ]
        ),
        b=np.array([*_TSIT5_B, 0.0]),
        b_error=np.array(
            [
                0.0017800110522257773,
                0.0008164344596567463,
                -0.007880878010261994,
                0.1447110071732629,
                -0.5823571654525552,
                0.45808210592918686,
                -0.015151515151515152,
            ]
        ),
        c=np.array([0.0, 0.161, 0.327, 0.9, 0.9800255409045097, 1.0, 1.0]),
        fsal=True,
        order=5,
    ),
}
# fmt: on
"""The methods by name (the ``solver`` option)."""

_DOPRI5_MID = np.array(
    [
        0.10013431883002395, 0.0, 0.3918321794184259, -0.02982460176594817, 0.05893268337240795,
        -0.04497888809104361, 0.023904308236133973,
    ]
)  # fmt: skip


@njit(cache=False, error_model="numpy", _nrt=False)
def interpolate(
    code: int, s: float, y0: np.ndarray, y1: np.ndarray, k: np.ndarray, out: np.ndarray
) -> None:
    """y at the fraction s of a step from y0 to y1 with stage increments k (h f_i)."""
    last = k.shape[0] - 1
    if code == RK4:
        for j in range(y0.shape[0]):
            f0, f1 = k[0, j], k[last, j]
            a = f0 + f1 + 2.0 * y0[j] - 2.0 * y1[j]
            b = -2.0 * f0 - f1 - 3.0 * y0[j] + 3.0 * y1[j]
            out[j] = ((a * s + b) * s + f0) * s + y0[j]
    elif code == DOPRI5:
        for j in range(y0.shape[0]):
            f0, f1 = k[0, j], k[last, j]
            mid = y0[j]
            for i in range(last + 1):
                mid += _DOPRI5_MID[i] * k[i, j]
            a = 2.0 * (f1 - f0) - 8.0 * (y1[j] + y0[j]) + 16.0 * mid
            b = 5.0 * f0 - 3.0 * f1 + 18.0 * y0[j] + 14.0 * y1[j] - 32.0 * mid
            c = f1 - 4.0 * f0 - 11.0 * y0[j] - 5.0 * y1[j] + 16.0 * mid
            out[j] = (((a * s + b) * s + c) * s + f0) * s + y0[j]
    else:  # Tsit5
        t, t2 = s, s * s
        w = (
            -1.0530884977290216
            * t
            * (t - 1.3299890189751412)
            * (t2 - 1.4364028541716351 * t + 0.7139816917074209),
            0.1017 * t2 * (t2 - 2.1966568338249754 * t + 1.2949852507374631),
            2.490627285651252793 * t2 * (t2 - 2.38535645472061657 * t + 1.57803468208092486),
            -16.54810288924490272 * (t - 1.21712927295533244) * (t - 0.61620406037800089) * t2,
            47.37952196281928122 * (t - 1.203071208372362603) * (t - 0.658047292653547382) * t2,
            -34.87065786149660974 * (t - 1.2) * (t - 0.666666666666666667) * t2,
            2.5 * (t - 1.0) * (t - 0.6) * t2,
        )
        for j in range(y0.shape[0]):
            acc = 0.0
            for i in range(7):
                acc += w[i] * k[i, j]
            out[j] = y0[j] + acc
