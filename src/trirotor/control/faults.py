"""Motor faults in the law, and the supervisor that switches laws when a fault is detected
(issue "Rotor failure").

- :class:`MotorFault`: at t_f the named rotors' motors stop (torque zero; the rotor spins down by
  its drag) or stick (torque held at a given value). It acts between the controller's command
  and the motors, so it is part of the law: :class:`Faulted` wraps any controller whose law gives
  torques directly, and both backends read it from the one law (``law(xp, ...)``); t_f is a jump
  time, so the simulators' steps land on it. Faults of the vehicle itself (a propeller lost, a
  loss of effectiveness) are in :mod:`trirotor.model.faults`.
- :class:`Supervisor`: flies the nominal law until the failure is detected (t_f + delay), then
  the recovery law (:mod:`trirotor.control.recovery`) about the reference position.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from trirotor.analysis.failure import check_failed
from trirotor.control.base import Controller, Law, Signals
from trirotor.control.references import Reference
from trirotor.errors import InputError

__all__ = ["Faulted", "MotorFault", "Supervisor", "stopped_motors"]


class MotorFault(eqx.Module):
    """Motors that fail at ``time``: their torque becomes ``held`` (zero: stopped)."""

    time: Float[Array, ""]
    failed: Float[Array, " n"]
    """1.0 for a failed motor, 0.0 for a working one."""
    held: Float[Array, " n"]
    """Torque (N m) a failed motor delivers from ``time`` on: 0 stopped, else stuck."""

    def apply(self, xp: Any, t: Any, u: Any) -> Any:
        """The torques the motors deliver when ``u`` is commanded at time t."""
        faulty = self.failed * self.held + (1.0 - self.failed) * u
        return xp.where(t >= self.time, faulty, u)


def stopped_motors(
    n_rotors: int, failed: Sequence[int], time: float, held: Sequence[float] | None = None
) -> MotorFault:
    """The fault "rotors ``failed`` (1-based) stop at ``time``" (or stick at ``held`` N m)."""
    failed = check_failed(n_rotors, failed)
    if not np.isfinite(time):
        raise InputError(f"time: the fault time must be finite (s), got {time!r}")
    mask = np.array([float(i + 1 in failed) for i in range(n_rotors)])
    torque = np.zeros(n_rotors) if held is None else np.asarray(held, dtype=float)
    if torque.shape != (n_rotors,) or not np.all(np.isfinite(torque)):
        raise InputError(f"held: expected {n_rotors} finite torques (N m), got {held!r}")
    return MotorFault(jnp.asarray(float(time)), jnp.asarray(mask), jnp.asarray(mask * torque))


class Faulted(Controller):
    """``controller`` flown through faulty motors (see :class:`MotorFault`)."""

    controller: Controller
    fault: MotorFault

    @property
    def reference(self) -> Reference | None:
        return self.controller.reference

    def law(self, xp: Any, t: Any, x: Any, signals: Signals) -> Law:
        inner = self.controller.law(xp, t, x, signals)
        if inner.M is not None:
            raise TypeError("controller: a Faulted law needs torques directly (M is None)")
        return Law(M=None, w=self.fault.apply(xp, t, inner.w), y=inner.y)

    def jump_times(self) -> tuple[float, ...]:
        return (*self.controller.jump_times(), float(self.fault.time))


class Supervisor(Controller):
    """The nominal law until ``switch_time`` (failure time plus detection delay), then the
    recovery law; both follow ``reference``."""

    reference: Reference
    nominal: Controller
    recovery: Controller
    switch_time: Float[Array, ""] = eqx.field(converter=jnp.asarray)

    def law(self, xp: Any, t: Any, x: Any, signals: Signals) -> Law:
        a = self.nominal.law(xp, t, x, signals)
        b = self.recovery.law(xp, t, x, signals)
        if a.M is not None or b.M is not None:
            raise TypeError("nominal, recovery: a Supervisor's laws give torques directly")
        return Law(M=None, w=xp.where(t < self.switch_time, a.w, b.w), y=b.y)

    def jump_times(self) -> tuple[float, ...]:
        return (*self.reference.jump_times(), float(self.switch_time))
