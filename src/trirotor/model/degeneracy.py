"""Degenerate rotor layouts: a rotor that adds no independent thrust or moment.

:class:`~trirotor.model.airframe.Airframe` warns at construction
(:class:`DegenerateAirframeWarning`) with the rank of the thrust/moment map, so an analysis of
such a vehicle never starts unnoticed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["DegenerateAirframeWarning", "degeneracy", "wrench_map"]


class DegenerateAirframeWarning(UserWarning):
    """An airframe with a rotor that adds no independent thrust or moment (:func:`degeneracy`)."""


def wrench_map(airframe: Any) -> np.ndarray:
    """The thrust/moment map W (6 x n) of an :class:`~trirotor.model.airframe.Airframe`:
    column i is the force and moment about the centre of mass of rotor i per unit Omega_i^2,
    k_i h_i [a_i; r_i x a_i]."""
    k = np.asarray(airframe.thrust_coefficients) * np.asarray(airframe.handedness)
    a, r = np.asarray(airframe.axes), np.asarray(airframe.positions)
    return (k[:, None] * np.hstack([a, np.cross(r, a)])).T


def degeneracy(airframe: Any) -> str | None:
    """What makes the airframe degenerate, or None: a rotor with no thrust (a zero column of the
    thrust/moment map :func:`wrench_map`) or two rotors whose columns are parallel (the same
    place and axis, so they act as one). The message gives the map's rank."""
    W = wrench_map(airframe)
    scale = np.linalg.norm(W, axis=0)
    s = np.linalg.svd(W, compute_uv=False)
    rank = int(np.sum(s > 1e-9 * max(float(s[0]), 1e-300))) if s.size else 0
    where = f"the thrust/moment map has rank {rank} for {airframe.n_rotors} rotors"
    for i in range(airframe.n_rotors):
        if scale[i] == 0.0:
            return f"{where}: rotor {i + 1} has zero thrust coefficient and adds no thrust"
    unit = W / scale
    for i in range(airframe.n_rotors):
        for j in range(i + 1, airframe.n_rotors):
            if abs(abs(float(unit[:, i] @ unit[:, j])) - 1.0) < 1e-12:
                return (
                    f"{where}: rotors {i + 1} and {j + 1} give parallel thrust and moment (the "
                    "same place and axis), so they act as one rotor"
                )
    return None
