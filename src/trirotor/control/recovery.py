"""Rotor faults in a run, and controllers that recover from them (issue "Rotor failure").

- :class:`MotorFault`: at t_f the named rotors' motors stop (torque zero; the rotor spins down by
  its drag) or stick (torque held at a given value). It acts between the controller's command
  and the motors, so it is part of the law: :class:`Faulted` wraps any controller whose law gives
  torques directly, and both backends read it from the one law (``law(xp, ...)``); t_f is a jump
  time, so the simulators' steps land on it.
- :func:`recovery_hover`: the relaxed-hover LQR of the degraded vehicle, synthesised from the
  airframe and the failure set by :func:`trirotor.analysis.failure.analyze_failure`. Where the
  degraded hover exists only with a working rotor at zero or negative thrust, that rotor is
  stopped as well (Mueller and D'Andrea, ICRA 2014: with one propeller lost, the opposite one is
  turned off and the vehicle spins on the remaining pair); where a non-spinning hover with margin
  remains, it is flown (no spin where none is needed).
- :class:`Supervisor`: flies the nominal law until the failure is detected (t_f + delay), then
  the recovery law about the reference position.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from trirotor.analysis.controllability import Linearization
from trirotor.analysis.failure import FailureAnalysis, Hover, analyze_failure, check_failed
from trirotor.control.base import Controller, Law, Signals
from trirotor.control.lqr import lqr
from trirotor.control.references import Reference, SetPoint
from trirotor.control.relaxed_hover import BrysonLimits, _linearize, _yaw_free, yaw_frame_state
from trirotor.model.dynamics import EulerModel, QuaternionModel

__all__ = [
    "Faulted",
    "MotorFault",
    "RecoveryDesign",
    "RecoveryHover",
    "Supervisor",
    "recovery_hover",
    "stopped_motors",
]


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
        raise ValueError(f"time: the fault time must be finite (s), got {time!r}")
    mask = np.array([float(i + 1 in failed) for i in range(n_rotors)])
    torque = np.zeros(n_rotors) if held is None else np.asarray(held, dtype=float)
    if torque.shape != (n_rotors,) or not np.all(np.isfinite(torque)):
        raise ValueError(f"held: expected {n_rotors} finite torques (N m), got {held!r}")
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


class RecoveryHover(Controller):
    """u = u* - K sat(r - r*) about the degraded vehicle's hover, r the yaw-free state.

    sat clips each deviation to ``limit`` (Bryson's limits times a factor), which bounds the
    command far from the hover (just after the switch the spin error is the whole spin rate).
    It does not by itself carry the quadrotor from its nominal hover into the spinning one:
    see docs/failure.md for what was measured.
    """

    reference: Reference
    K: Float[Array, "m r"]
    r_star: Float[Array, " r"]
    u_star: Float[Array, " m"]
    limit: Float[Array, " r"]

    def law(self, xp: Any, t: Any, x: Any, signals: Signals) -> Law:
        r, r_dot = signals.reference(1)
        state, _, _ = yaw_frame_state(xp, x, r, r_dot)
        dr = xp.clip(state - self.r_star, -self.limit, self.limit)
        return Law(M=None, w=self.u_star - self.K @ dr, y=x[0:3] - r)


@dataclass(frozen=True)
class RecoveryDesign:
    """The recovery law, the analysis it rests on and the hover it flies."""

    controller: RecoveryHover
    analysis: FailureAnalysis
    stopped: tuple[int, ...]
    """1-based rotors the law keeps at zero torque: the failed ones and any stopped on purpose."""
    hover: Hover
    closed_loop_eigenvalues: np.ndarray

    @property
    def stable(self) -> bool:
        return bool(np.all(self.closed_loop_eigenvalues.real < 0))


def recovery_hover(
    model: EulerModel | QuaternionModel,
    failed: Sequence[int],
    reference: Reference | None = None,
    *,
    limits: BrysonLimits | None = None,
    saturation: float = 1.0,
    analysis: FailureAnalysis | None = None,
) -> RecoveryDesign:
    """The relaxed-hover LQR of the vehicle with rotors ``failed`` (1-based) stopped.

    The LQR acts on the working rotors only and on the yaw-free states without the stopped
    rotors' speeds (they decay by their drag); its gain has zero rows for the stopped rotors.
    Each state deviation fed back is clipped to ``saturation`` times its Bryson limit.

    Raises:
        ValueError: if no hover with positive thrust margin remains, even with the zero-thrust
            rotors stopped, or its linearization is not stabilizable.
    """
    limits = limits or BrysonLimits()
    a = analysis or analyze_failure(model, failed)
    chosen = a if a.flown is not None else a.restored
    if chosen is None or chosen.flown is None:
        raise ValueError(f"failed {list(a.failed)}: no hover to recover to: {a.summary}")
    hover = chosen.flown
    stopped = chosen.failed
    eq = hover.equilibrium
    q = model.quaternion()
    reduced = _yaw_free(q)
    n = q.n_inputs
    full = _linearize(reduced, reduced.F, eq, eq.torques, reduced.input_names)
    working = [i for i in range(n) if i + 1 not in stopped]
    states = [*range(11), *(11 + i for i in working)]
    lin = Linearization(
        A=full.A[np.ix_(states, states)],
        B=full.B[np.ix_(states, working)],
        x0=full.x0[states],
        u0=full.u0[working],
        state_names=tuple(full.state_names[i] for i in states),
        input_names=tuple(full.input_names[i] for i in working),
        state_scale=full.state_scale[states],
    )
    hover_speed = float(np.max(np.abs(eq.rotor_speeds)))
    tau = limits.torque_fraction * max(float(np.max(np.abs(eq.torques[working]))), 1e-12)
    try:
        lq = lqr(lin, Q=limits.Q(hover_speed, len(working)), R=np.eye(len(working)) / tau**2)
    except ValueError as exc:
        raise ValueError(
            f"failed {list(stopped)}: not stabilizable about the hover: {exc}"
        ) from None
    K = np.zeros((n, full.A.shape[0]))
    K[np.ix_(working, states)] = lq.K
    u_star = np.where(np.isin(np.arange(n), working), eq.torques, 0.0)
    Q_all = limits.Q(hover_speed, n)
    controller = RecoveryHover(
        reference=reference or SetPoint([0.0, 0.0, 0.0]),
        K=jnp.asarray(K),
        r_star=jnp.asarray(eq.reduced_state),
        u_star=jnp.asarray(u_star),
        limit=jnp.asarray(saturation / np.sqrt(np.diag(Q_all))),
    )
    return RecoveryDesign(controller, a, stopped, hover, lq.closed_loop_eigenvalues)
