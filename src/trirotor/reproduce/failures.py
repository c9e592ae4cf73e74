"""The report's rotor-failure tables (Theorems 1-2 after a rotor fails): a module of its own, so
that the second process computing them (the pipeline's) imports the analyses alone."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

from trirotor.analysis.failure import FailureAnalysis, analyze_failure, failure_sets
from trirotor.model.airframe import preset
from trirotor.model.dynamics import EulerModel
from trirotor.reproduce.evidence_types import FailureTable

__all__ = [
    "FAILURE_PRESETS",
    "analyze_cases",
    "dealt",
    "failure_cases",
    "failure_tables",
    "gathered",
]

FAILURE_PRESETS = ("paper", "quadrotor", "hexarotor")

T = TypeVar("T")


def failure_cases(max_size: int) -> list[tuple[str, tuple[int, ...]]]:
    """Every (preset, failed rotors) of the tables, in their order: each failure set up to
    ``max_size`` rotors (``failure_sets``) of each of :data:`FAILURE_PRESETS`."""
    return [
        (name, tuple(s))
        for name in FAILURE_PRESETS
        for s in failure_sets(preset(name).n_rotors, max_size=max_size)
    ]


def analyze_cases(cases: Sequence[tuple[str, tuple[int, ...]]]) -> list[FailureAnalysis]:
    """:func:`~trirotor.analysis.failure.analyze_failure` of each (preset, failed rotors)."""
    models: dict[str, EulerModel] = {}
    return [
        analyze_failure(models.setdefault(name, EulerModel(preset(name))), failed)
        for name, failed in cases
    ]


def failure_tables(
    max_size: int, analyses: Sequence[FailureAnalysis] | None = None
) -> tuple[FailureTable, ...]:
    """The table of each of :data:`FAILURE_PRESETS`: the analyses of :func:`failure_cases`
    (``analyses``, in their order, when computed elsewhere)."""
    cases = failure_cases(max_size)
    analyses = analyze_cases(cases) if analyses is None else list(analyses)
    if len(analyses) != len(cases):
        raise ValueError(f"analyses: {len(analyses)} for the {len(cases)} failure cases")
    return tuple(
        FailureTable(name, tuple(a for (n, _), a in zip(cases, analyses, strict=True) if n == name))
        for name in FAILURE_PRESETS
    )


def dealt(cases: Sequence[T], n: int) -> list[list[T]]:
    """``cases`` dealt in turn into ``n`` parts (case k to part k % n), so that each part has
    some of every preset's cases, cheap and dear alike; :func:`gathered` undoes it."""
    return [list(cases[k::n]) for k in range(n)]


def gathered(parts: Sequence[Sequence[T]]) -> list[T]:
    """The items of :func:`dealt` parts (or of values computed from them) in the cases' order."""
    m = len(parts)
    return [parts[k % m][k // m] for k in range(sum(map(len, parts)))]
