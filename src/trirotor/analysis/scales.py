"""Characteristic magnitudes that make rank decisions dimensionless."""

from __future__ import annotations

import numpy as np

from trirotor.analysis.equilibria import Equilibrium
from trirotor.model.airframe import Airframe

__all__ = ["euler_scales", "time_scale"]


def time_scale(airframe: Airframe) -> tuple[float, float]:
    """(L, T): the largest arm (m) and the pendulum time sqrt(L / g) (s)."""
    L = max(float(np.max(np.linalg.norm(np.asarray(airframe.positions), axis=1))), 1e-3)
    g = float(airframe.gravity) or 1.0
    return L, float(np.sqrt(L / g))


def euler_scales(airframe: Airframe, eq: Equilibrium) -> tuple[np.ndarray, np.ndarray]:
    """Magnitudes of the Euler-form states [xi, xi_dot, eta, eta_dot, Omega] and of the inputs:
    L, L/T, 1 rad, 1/T, the operating rotor speed, and the operating torque."""
    L, T = time_scale(airframe)
    n = airframe.n_rotors
    Omega = max(float(np.max(np.abs(eq.rotor_speeds))), 1.0)
    tau = max(float(np.max(np.abs(eq.torques))), 1e-12)
    x = np.concatenate(
        [np.full(3, L), np.full(3, L / T), np.ones(3), np.full(3, 1 / T), np.full(n, Omega)]
    )
    return x, np.full(n, tau)
