"""Closed-loop simulation: one front door (:mod:`~trirotor.simulation.api`), the options, events
and results both backends share (:mod:`~trirotor.simulation.runs`), and two backends: diffrax
(the reference) and kernels generated for numba (:mod:`~trirotor.simulation.fast`)."""

from trirotor.simulation.api import simulate, simulate_ensemble
from trirotor.simulation.runs import BACKENDS, EVENTS, SimulationOptions

__all__ = ["BACKENDS", "EVENTS", "SimulationOptions", "simulate", "simulate_ensemble"]
