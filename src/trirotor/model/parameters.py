"""The flat float64 parameter vector p of the generated kernels, filled from an Airframe.

One compiled kernel serves every airframe with the same rotor count and conventions because no
airframe number is baked into the code: the kernels read them from p. Besides the airframe's own
numbers p carries a few derived ones (1/m, J_r^-1, 1/J_p, r_i x a_i) so the kernels multiply
instead of dividing or solving; the generated kernel module appends the parameter-only
subexpressions of its kernels (``CompiledModel.parameters``,
:mod:`trirotor.simulation.fast.codegen`).
"""

from __future__ import annotations

import numpy as np

from trirotor.model.airframe import Airframe

__all__ = ["ROTOR_FIELDS", "SCALAR_FIELDS", "n_parameters", "parameter_names", "parameter_vector"]

_SYM = ("xx", "yy", "zz", "xy", "xz", "yz")
_SYM_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))

SCALAR_FIELDS: tuple[str, ...] = (
    "m",  # mass (kg)
    "inv_m",  # 1 / m
    "g",  # gravity (m/s^2)
    *(f"J_{s}" for s in _SYM),  # J_r, paper Eq. 10 (symmetric: 6 entries)
    *(f"Jinv_{s}" for s in _SYM),  # J_r^-1
    *(f"Dr_{s}" for s in _SYM),  # D_r, paper Eq. 13
)
"""Names of the airframe-wide entries of p, in order."""

ROTOR_FIELDS: tuple[str, ...] = (
    "rx", "ry", "rz",  # position r_i (m)
    "ax", "ay", "az",  # unit axis a_i
    "mx", "my", "mz",  # r_i x a_i, the moment arm of the thrust
    "kh",  # handedness * thrust coefficient (N s^2), paper Eq. 4
    "Jp",  # spin inertia J_p (kg m^2)
    "inv_Jp",  # 1 / J_p
    "Dp",  # rotor drag D_p (N m s), paper Eq. 1 / 13
)  # fmt: skip
"""Names of the per-rotor entries of p (rotor i's block follows rotor i-1's)."""


def n_parameters(n_rotors: int) -> int:
    """Length of p for ``n_rotors`` rotors."""
    return len(SCALAR_FIELDS) + len(ROTOR_FIELDS) * n_rotors


def parameter_names(n_rotors: int) -> tuple[str, ...]:
    """Names of the entries of p, e.g. ``("m", ..., "kh_1", ...)`` (rotors numbered from 1)."""
    rotor = tuple(f"{f}_{i + 1}" for i in range(n_rotors) for f in ROTOR_FIELDS)
    return (*SCALAR_FIELDS, *rotor)


def _sym6(M: np.ndarray) -> list[float]:
    return [float(M[i, j]) for i, j in _SYM_INDEX]


def parameter_vector(airframe: Airframe) -> np.ndarray:
    """p for ``airframe`` (layout: :func:`parameter_names`)."""
    m = float(airframe.mass)
    J = np.asarray(airframe.inertia, dtype=float)
    Jinv = np.linalg.inv(J)
    Jinv = 0.5 * (Jinv + Jinv.T)  # symmetric to rounding; the kernels read one triangle
    values = [m, 1.0 / m, float(airframe.gravity), *_sym6(J), *_sym6(Jinv)]
    values += _sym6(np.asarray(airframe.body_drag, dtype=float))
    for r in airframe.rotors:
        position = np.asarray(r.position, dtype=float)
        axis = np.asarray(r.axis, dtype=float)
        Jp = float(r.spin_inertia)
        values += [*position, *axis, *np.cross(position, axis)]
        values += [float(r.handedness) * float(r.thrust_coefficient), Jp, 1.0 / Jp, float(r.drag)]
    p = np.asarray(values, dtype=np.float64)
    assert p.shape == (n_parameters(airframe.n_rotors),)
    return p
