"""Plant faults during a run: a propeller lost, a partial loss of effectiveness (issue 15).

A plant fault changes the vehicle, not the law: from its time t_f on, the plant is the airframe
that the fault's ``degrade`` gives, an ordinary :class:`~trirotor.model.airframe.Airframe` (so
the post-fault model is a model like any other, for the analyses as for the simulators). The
motor faults (a rotor stopped or stuck) act between the command and the motor and are laws:
:mod:`trirotor.control.faults`.

- :class:`PropellerLost`: rotor i's thrust coefficient k_i and drag coefficient D_p,i become 0
  (the model has one drag coefficient per rotor, the propeller's; with ``rotor_drag="relative"``
  it is read as friction and is zeroed all the same); its motor still turns a bare hub. The hub
  keeps the rotor's spin inertia J_p,i, and the body its mass m and inertia J_r: the airframe
  gives no split of J_p between motor and propeller, and the propeller's share of m and J_r is
  small; keeping them keeps every state continuous at t_f (no jump of Omega_i or of the angular
  momentum). With D_p,i = 0 nothing opposes the motor torque, so a hub under a steady torque
  spins up without bound (the model has no back-EMF), until the run's rotor-speed event stops it.
- :class:`LossOfEffectiveness`: k_i becomes ``factor`` k_i, factor in (0, 1) (a damaged
  propeller); its drag is kept.

:func:`faulted_plant` gives the plant through its faults (:class:`FaultedPlant`), the phases
between fault times; the fault times are jumps of the vector field, and the simulators' steps
land on them as on reference switches (:mod:`trirotor.simulation.steps`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from trirotor.errors import InputError, check_number
from trirotor.model.airframe import Airframe
from trirotor.model.dynamics import QuaternionModel

__all__ = ["Fault", "FaultedPlant", "LossOfEffectiveness", "PropellerLost", "faulted_plant"]


def _check(fault: Any, field: str, unit: str = "", **interval: Any) -> None:
    """Check ``fault.field`` and keep it as a plain int or float (a JSON-able record)."""
    name = f"{type(fault).__name__}.{field}{unit}"
    object.__setattr__(fault, field, check_number(getattr(fault, field), name, **interval))


def _set_rotor(airframe: Airframe, rotor: int, **values: float) -> Airframe:
    """``airframe`` with rotor ``rotor`` (1-based) given the coefficients ``values``."""
    r = airframe.rotors[rotor - 1]
    return eqx.tree_at(
        lambda a: [getattr(a.rotors[rotor - 1], k) for k in values],
        airframe,
        [jnp.asarray(v, dtype=getattr(r, k).dtype) for k, v in values.items()],
    )


@dataclass(frozen=True)
class _RotorFault:
    """What every plant fault has: the rotor (1-based) and the time (s) it fails at."""

    rotor: int
    time: float

    def __post_init__(self) -> None:
        _check(self, "rotor", " (1-based)", low=1, integer=True)
        _check(self, "time", " (s)")


@dataclass(frozen=True)
class PropellerLost(_RotorFault):
    """Rotor ``rotor`` (1-based) loses its propeller at ``time`` (s): no thrust, no drag."""

    def degrade(self, airframe: Airframe) -> Airframe:
        """The airframe after the fault: k_i = 0 and D_p,i = 0 (J_p,i, m and J_r kept)."""
        return _set_rotor(airframe, self.rotor, thrust_coefficient=0.0, drag=0.0)


@dataclass(frozen=True)
class LossOfEffectiveness(_RotorFault):
    """Rotor ``rotor`` (1-based) keeps ``factor`` (in (0, 1)) of its thrust from ``time`` (s)."""

    factor: float

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self, "factor", low=0.0, high=1.0, low_open=True, high_open=True)

    def degrade(self, airframe: Airframe) -> Airframe:
        """The airframe after the fault: k_i times ``factor`` (its drag kept)."""
        k = airframe.rotors[self.rotor - 1].thrust_coefficient
        return _set_rotor(airframe, self.rotor, thrust_coefficient=self.factor * k)


Fault = PropellerLost | LossOfEffectiveness
"""A plant fault."""


class FaultedPlant(eqx.Module):
    """The plant through its faults: ``models[0]`` before ``times[0]``, ``models[k]`` from
    ``times[k - 1]`` on (times increasing; none: the vehicle never fails)."""

    models: tuple[QuaternionModel, ...]
    times: Float[Array, " k"]

    @property
    def model(self) -> QuaternionModel:
        """The vehicle before any fault."""
        return self.models[0]

    @property
    def degraded(self) -> QuaternionModel:
        """The vehicle after every fault (what an analysis of the degraded vehicle takes)."""
        return self.models[-1]

    def F(self, t: Any, x: Array, u: Array) -> Array:
        """x_dot = F(x, u) of the phase in force at time t (t >= a fault's time: that fault has
        happened). Each phase's F is evaluated and one selected, so that before a fault time
        the run is the fault-free one bit for bit."""
        dx = self.models[0].F(x, u)
        for k in range(1, len(self.models)):
            dx = jnp.where(t >= self.times[k - 1], self.models[k].F(x, u), dx)
        return dx


def faulted_plant(model: QuaternionModel, faults: Sequence[Fault] = ()) -> FaultedPlant:
    """``model`` through ``faults``: one phase per distinct fault time, each fault's
    degradation applied from its time on (faults at one time in the order given).

    Raises:
        InputError: if an entry is not a fault or names a rotor ``model`` does not have.
    """
    if isinstance(faults, PropellerLost | LossOfEffectiveness):
        raise InputError(f"faults: expected a list of faults, got the one fault {faults!r}")
    faults = list(faults)
    n = model.n_inputs
    for i, fault in enumerate(faults):
        if not isinstance(fault, PropellerLost | LossOfEffectiveness):
            raise InputError(
                f"faults[{i}]: expected a PropellerLost or LossOfEffectiveness, got {fault!r}"
            )
        check_number(fault.rotor, f"faults[{i}].rotor (1-based)", low=1, high=n, integer=True)
    times = sorted({float(f.time) for f in faults})
    models, airframe = [model], model.airframe
    for time in times:
        for fault in faults:
            if float(fault.time) == time:
                airframe = fault.degrade(airframe)
        models.append(eqx.tree_at(lambda m: m.airframe, model, airframe))
    return FaultedPlant(tuple(models), jnp.asarray(np.array(times, dtype=np.float64)))
