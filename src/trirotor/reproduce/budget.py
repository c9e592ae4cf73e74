"""How much a reproduction runs: the full budget or the quick one the tests use."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BACKEND", "FULL", "QUICK", "Budget"]


@dataclass(frozen=True)
class Budget:
    """How much is run: the full reproduction or the quick one used by the tests (whose
    rotor-failure tables hold the single failures only, ``failure_set_size`` 1)."""

    basin_points: int
    """The basin maps' roll x pitch grid: basin_points x basin_points starts."""
    basin_half_width_deg: float
    basin_duration: float
    recovery_runs: int
    theorem2_layouts: int
    scenario_duration: float | None
    """None: each scenario's own duration."""
    map_points: int
    movie_seconds: float
    failure_set_size: int  # the rotor-failure tables' largest set (3: singles, pairs, triples)


FULL = Budget(
    basin_points=32,
    basin_half_width_deg=45.0,
    basin_duration=40.0,
    recovery_runs=20,
    theorem2_layouts=10,
    scenario_duration=None,
    map_points=12,
    movie_seconds=10.0,
    failure_set_size=3,
)
QUICK = Budget(
    basin_points=4,
    basin_half_width_deg=45.0,
    basin_duration=6.0,
    recovery_runs=3,
    theorem2_layouts=2,
    scenario_duration=4.0,
    map_points=4,
    movie_seconds=2.0,
    failure_set_size=1,  # single failures only
)

BACKEND = "numba"
"""Every closed-loop run: the compiled kernels, which the tests hold to the diffrax simulator."""
