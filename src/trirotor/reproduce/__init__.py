"""Reproduce the paper end to end: analyses, scenarios, figures, movie and the claims report.

The pipeline is imported when first asked for (PEP 562), so that a second process that needs one
step's module does not import every step's dependencies."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from trirotor.reproduce.claims import Claim, Verdict
    from trirotor.reproduce.pipeline import Reproduction, reproduce

__all__ = ["Claim", "Reproduction", "Verdict", "reproduce"]

_HOMES = {
    "Claim": "claims",
    "Verdict": "claims",
    "Reproduction": "pipeline",
    "reproduce": "pipeline",
}


def __getattr__(name: str) -> object:
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
