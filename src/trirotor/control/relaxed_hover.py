"""Controllers that fly the trirotor where output zeroing alone does not (beyond the paper).

Both linearize about the spinning hover (paper Eq. 29) on the yaw-free model of
:mod:`trirotor.model.reduced`, where the hover is an equilibrium and the linearization time
invariant,
and close the loop with an LQR (python-control, Bryson-rule weights):

- :class:`RelaxedHover` (after Mueller and D'Andrea's "relaxed hover"): u = u* - K (r - r*), r the
  14-state yaw-free state of the position error. psi is left free; the horizontal error is taken
  in the yawed frame.
- :class:`StabilizedOutputZeroing`: the paper's exact output linearization stays as the inner loop
  (xi''' = v), and the outer loop v = Rz(psi) v_yaw, v_yaw = -K (r - r*) is an LQR on the
  linearization *of that loop*, fed back from every yaw-free state, attitude and rates included,
  so the zero dynamics are stabilized instead of left to themselves.

Large moves: the position error fed back is clipped to ``max_error`` metres ("carrot"), and the
reference can be shaped (:class:`~trirotor.control.references.Switched`, minimum jerk).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from trirotor.analysis.controllability import Linearization, linearize
from trirotor.analysis.equilibria import Equilibrium, find_relative_equilibrium, vertical_in_body
from trirotor.control.base import Controller, Law, Signals
from trirotor.control.lqr import LQRDesign, lqr
from trirotor.control.output_zeroing import OutputZeroing, output_zeroing
from trirotor.control.outputs import PositionOutput
from trirotor.control.references import Reference, SetPoint
from trirotor.errors import check_number
from trirotor.model.dynamics import QuaternionModel
from trirotor.model.reduced import YawReducedModel
from trirotor.model.rotation import euler_from_quaternion, euler_rate_matrix

__all__ = [
    "BrysonLimits",
    "RelaxedHover",
    "StabilizedOutputZeroing",
    "relaxed_hover",
    "stabilized_output_zeroing",
    "tilt_from_attitude",
    "tilt_from_hover",
    "yaw_frame_state",
]


def _yaw(xp: Any, c: Any, s: Any) -> Any:
    """Rz(psi) from its cosine and sine."""
    return xp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_frame_state(xp: Any, x: Any, r: Any, r_dot: Any) -> tuple[Any, Any, Any]:
    """(r, cos psi, sin psi): the yaw-free state of a quaternion state x relative to the target
    r(t) with velocity r_dot(t).

    r = [Rz^T (xi - r), Rz^T (xi_dot - r_dot), phi, theta, phi_dot, theta_dot, psi_dot, Omega].
    """
    eta = euler_from_quaternion(x[6:10], xp)
    eta_dot = euler_rate_matrix(eta, xp) @ x[10:13]
    c, s = xp.cos(eta[2]), xp.sin(eta[2])
    Rt = _yaw(xp, c, s).T
    state = xp.concatenate([Rt @ (x[0:3] - r), Rt @ (x[3:6] - r_dot), eta[0:2], eta_dot, x[13:]])
    return state, c, s


def _carrot(xp: Any, dr: Any, max_error: Any) -> Any:
    """dr with its position part clipped to ``max_error`` metres."""
    e = dr[0:3]
    scale = xp.minimum(1.0, max_error / xp.maximum(xp.linalg.norm(e), 1e-300))
    return xp.concatenate([scale * e, dr[3:]])


@dataclass(frozen=True)
class BrysonLimits:
    """Largest acceptable deviations (Bryson's rule: weight = 1 / limit^2).

    Defaults for a 0.1 kg trirotor: 0.3 m, 1 m/s, 0.2 rad of tilt, 2 rad/s of tilt rate, 2 rad/s
    of yaw rate, 10 % of the hover rotor speed, and the hover torque (relaxed hover) or 5 m/s^3 of
    jerk (stabilized output zeroing) as the input.
    """

    position: float = 0.3
    velocity: float = 1.0
    tilt: float = 0.2
    tilt_rate: float = 2.0
    yaw_rate: float = 2.0
    rotor_speed_fraction: float = 0.1
    torque_fraction: float = 1.0
    jerk: float = 5.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            check_number(getattr(self, f.name), f"limits.{f.name}", low=0.0, low_open=True)

    def Q(self, hover_speed: float, n_rotors: int) -> np.ndarray:
        limits = np.concatenate(
            [
                np.full(3, self.position),
                np.full(3, self.velocity),
                np.full(2, self.tilt),
                np.full(2, self.tilt_rate),
                [self.yaw_rate],
                np.full(n_rotors, self.rotor_speed_fraction * hover_speed),
            ]
        )
        return np.diag(1.0 / limits**2)


def _design(lin: Linearization, Q: np.ndarray, R: np.ndarray) -> LQRDesign:
    try:
        return lqr(lin, Q=Q, R=R)
    except ValueError as exc:
        raise ValueError(f"not stabilizable about the spinning hover: {exc}") from None


def _yaw_free(model: QuaternionModel) -> YawReducedModel:
    return YawReducedModel(model.euler())


def _linearize(reduced: YawReducedModel, F, eq: Equilibrium, u0, input_names) -> Linearization:
    """Linearization of yaw-free dynamics F(r, u) at the hover (unscaled: LQR weights scale)."""
    return linearize(
        F,
        eq.reduced_state,
        u0,
        state_names=reduced.state_names,
        input_names=input_names,
        state_scale=np.ones(reduced.n_states),
    )


def _hover(model: QuaternionModel, equilibrium: Equilibrium | None) -> Equilibrium:
    eq = equilibrium or find_relative_equilibrium(model)
    if not eq.exists:
        raise ValueError(f"no spinning hover to stabilize: {eq.message}")
    return eq


class RelaxedHover(Controller):
    """u = u* - K (r - r*) about the spinning hover, r the yaw-free state (see module doc)."""

    reference: Reference
    K: Float[Array, "m r"]
    r_star: Float[Array, " r"]
    u_star: Float[Array, " m"]
    max_error: Float[Array, ""]

    def law(self, xp: Any, t: Any, x: Any, signals: Signals) -> Law:
        r, r_dot = signals.reference(1)
        state, _, _ = yaw_frame_state(xp, x, r, r_dot)
        u = self.u_star - self.K @ _carrot(xp, state - self.r_star, self.max_error)
        return Law(M=None, w=u, y=x[0:3] - r)


class StabilizedOutputZeroing(Controller):
    """Exact output linearization inside, an LQR on all yaw-free states outside."""

    inner: OutputZeroing
    K: Float[Array, "m r"]
    r_star: Float[Array, " r"]
    max_error: Float[Array, ""]

    @property
    def reference(self) -> Reference:
        return self.inner.output.reference

    def law(self, xp: Any, t: Any, x: Any, signals: Signals) -> Law:
        r, r_dot = signals.reference(1)
        state, c, s = yaw_frame_state(xp, x, r, r_dot)
        v = _yaw(xp, c, s) @ (-self.K @ _carrot(xp, state - self.r_star, self.max_error))
        inner = self.inner
        _, alpha, beta = signals.decoupling(inner.output, inner.model, inner.degrees)
        return Law(M=alpha, w=v - beta, y=x[0:3] - r)


@dataclass(frozen=True)
class Design:
    """A designed controller with its linearization and closed-loop spectrum."""

    controller: RelaxedHover | StabilizedOutputZeroing
    linearization: Linearization
    closed_loop_eigenvalues: np.ndarray
    equilibrium: Equilibrium

    @property
    def stable(self) -> bool:
        return bool(np.all(self.closed_loop_eigenvalues.real < 0))

    @property
    def spin_needed(self) -> bool:
        """False where a non-spinning hover exists (e.g. a quadrotor): then it is an ordinary
        hover LQR."""
        return abs(self.equilibrium.yaw_rate) > 1e-9


def relaxed_hover(
    model: QuaternionModel,
    reference: Reference | None = None,
    *,
    limits: BrysonLimits | None = None,
    max_error: float = 3.0,
    equilibrium: Equilibrium | None = None,
) -> Design:
    """Design the relaxed-hover LQR (any airframe with a stabilizable spinning hover)."""
    limits = limits or BrysonLimits()
    eq = _hover(model, equilibrium)
    reduced = _yaw_free(model)
    lin = _linearize(reduced, reduced.F, eq, eq.torques, reduced.input_names)
    hover_speed = float(np.max(np.abs(eq.rotor_speeds)))
    tau = limits.torque_fraction * max(float(np.max(np.abs(eq.torques))), 1e-12)
    Q = limits.Q(hover_speed, model.n_inputs)
    lq = _design(lin, Q, np.eye(model.n_inputs) / tau**2)
    controller = RelaxedHover(
        reference=reference or SetPoint([0.0, 0.0, 0.0]),
        K=jnp.asarray(lq.K),
        r_star=jnp.asarray(eq.reduced_state),
        u_star=jnp.asarray(eq.torques),
        max_error=jnp.asarray(max_error, dtype=float),
    )
    return Design(controller, lin, lq.closed_loop_eigenvalues, eq)


class _ZeroedLoop(eqx.Module):
    """The yaw-free dynamics under u = alpha^-1 (v - beta) of output zeroing (at psi = 0,
    Rz = I): a module, so that its linearization's traced program is kept by structure
    (:func:`~trirotor.analysis.controllability.jacobians`)."""

    reduced: YawReducedModel
    design_loop: OutputZeroing

    def __call__(self, r: Array, v: Array) -> Array:
        x = self.reduced.full_state(r)
        alpha, beta = self.design_loop.alpha_beta(0.0, x)
        return self.reduced.F(r, jnp.linalg.solve(alpha, v - beta))


def stabilized_output_zeroing(
    model: QuaternionModel,
    reference: Reference | None = None,
    *,
    limits: BrysonLimits | None = None,
    max_error: float = 3.0,
    equilibrium: Equilibrium | None = None,
) -> Design:
    """Design output zeroing (position output) with an outer LQR on every yaw-free state."""
    limits = limits or BrysonLimits()
    reference = reference or SetPoint([0.0, 0.0, 0.0])
    eq = _hover(model, equilibrium)
    inner = output_zeroing(model, PositionOutput(reference), jnp.asarray(eq.quaternion_state))
    reduced = _yaw_free(model)
    euler = reduced.model
    design_loop = output_zeroing(
        euler, PositionOutput(SetPoint([0.0, 0.0, 0.0])), jnp.asarray(eq.euler_state)
    )

    closed_loop = _ZeroedLoop(reduced, design_loop)
    lin = _linearize(reduced, closed_loop, eq, np.zeros(model.n_inputs), ("v_x", "v_y", "v_z"))
    hover_speed = float(np.max(np.abs(eq.rotor_speeds)))
    Q = limits.Q(hover_speed, model.n_inputs)
    lq = _design(lin, Q, np.eye(model.n_inputs) / limits.jerk**2)
    controller = StabilizedOutputZeroing(
        inner=inner,
        K=jnp.asarray(lq.K),
        r_star=jnp.asarray(eq.reduced_state),
        max_error=jnp.asarray(max_error, dtype=float),
    )
    return Design(controller, lin, lq.closed_loop_eigenvalues, eq)


def tilt_from_attitude(x: Array, attitude: Array) -> Array:
    """Angle (rad) between the body-frame vertical of the quaternion state x and that of the
    attitude (phi*, theta*): the hover's tilt with the hover as numbers, so one compile serves
    every hover."""
    R_e = euler_from_quaternion(x[6:10])
    b = vertical_in_body(R_e[0], R_e[1])
    b_star = vertical_in_body(attitude[0], attitude[1])
    return jnp.arccos(jnp.clip(b @ b_star, -1.0, 1.0))


def tilt_from_hover(x: Array, hover: Equilibrium) -> Array:
    """Angle (rad) between the body-frame vertical now and at the hover."""
    return tilt_from_attitude(x, jnp.asarray(hover.attitude))
