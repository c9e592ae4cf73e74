"""Reproduce the paper end to end: analyses, scenarios, figures, movie and the claims report."""

from trirotor.reproduce.claims import Claim, Verdict
from trirotor.reproduce.pipeline import Reproduction, reproduce

__all__ = ["Claim", "Reproduction", "Verdict", "reproduce"]
