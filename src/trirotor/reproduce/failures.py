"""The report's rotor-failure tables (Theorems 1-2 after a rotor fails): a module of its own, so
that the second process computing them (the pipeline's) imports the analyses alone."""

from __future__ import annotations

from trirotor.analysis.failure import analyze_failure, failure_sets
from trirotor.model.airframe import preset
from trirotor.model.dynamics import EulerModel
from trirotor.reproduce.evidence_types import FailureTable

__all__ = ["FAILURE_PRESETS", "failure_tables"]

FAILURE_PRESETS = ("paper", "quadrotor", "hexarotor")


def failure_tables(max_size: int) -> tuple[FailureTable, ...]:
    """:func:`~trirotor.analysis.failure.analyze_failure` of every failure set up to
    ``max_size`` rotors (``failure_sets``) of each of :data:`FAILURE_PRESETS`."""
    tables = []
    for name in FAILURE_PRESETS:
        model = EulerModel(preset(name))
        sets = failure_sets(model.n_inputs, max_size=max_size)
        tables.append(FailureTable(name, tuple(analyze_failure(model, s) for s in sets)))
    return tuple(tables)
