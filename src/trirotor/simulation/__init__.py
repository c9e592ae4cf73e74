"""Closed-loop simulation: one front door, two backends (diffrax and generated numba kernels)."""

from trirotor.simulation.diffrax_backend import (
    BACKENDS,
    EVENTS,
    SimulationOptions,
    simulate,
    simulate_ensemble,
)

__all__ = ["BACKENDS", "EVENTS", "SimulationOptions", "simulate", "simulate_ensemble"]
