"""The two modelling conventions of a vehicle model, validated in one place.

- ``reaction``: ``"physical"`` (default; the motor torque reaches the body only through the
  inertial coupling, so total angular momentum is conserved when thrust, gravity and drag vanish)
  or ``"paper"`` (paper Eq. 2: an extra -tau on the body; see docs/theory.md).
- ``rotor_drag``: ``"absolute"`` (default; D_p acts on the rotor's absolute spin rate, paper
  Eq. 13) or ``"relative"`` (on the speed relative to the body, paper Eq. 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

__all__ = ["REACTIONS", "ROTOR_DRAGS", "Conventions", "Reaction", "RotorDrag"]

Reaction = Literal["physical", "paper"]
RotorDrag = Literal["absolute", "relative"]
REACTIONS: tuple[str, ...] = get_args(Reaction)
ROTOR_DRAGS: tuple[str, ...] = get_args(RotorDrag)


@dataclass(frozen=True)
class Conventions:
    """The reaction and rotor-drag conventions of a model (hashable, usable as a cache key).

    Raises:
        ValueError: naming the field and its valid values, for a value outside them.
    """

    reaction: Reaction = "physical"
    rotor_drag: RotorDrag = "absolute"

    def __post_init__(self) -> None:
        if self.reaction not in REACTIONS:
            raise ValueError(f"reaction: must be one of {REACTIONS}, got {self.reaction!r}")
        if self.rotor_drag not in ROTOR_DRAGS:
            raise ValueError(f"rotor_drag: must be one of {ROTOR_DRAGS}, got {self.rotor_drag!r}")
