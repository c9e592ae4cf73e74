"""Controllers that recover from rotor failures (issue "Rotor failure"); the faults and the
supervisor that switches to them are in :mod:`trirotor.control.faults`.

- :func:`recovery_hover`: the recovery of the degraded vehicle, synthesised from the airframe
  and the failure set by :func:`trirotor.analysis.failure.analyze_failure`: an LQR
  gain-scheduled on the spin and the stopped rotors' speed (:class:`ScheduledRecovery`, over the
  :func:`frozen_hovers` between the moment of the switch and the spinning hover), since the spin
  builds only through the drags, over many seconds, while the position must be held. It flies
  the analysis' choice (:attr:`~trirotor.analysis.failure.FailureAnalysis.recovery`): no spin
  where none is needed, so a non-spinning hover with margin first (one schedule node), on the
  working rotors or with the zero-thrust ones stopped as well (the hexarotor, Du et al. 2015),
  and a spinning one only where none remains (Mueller and D'Andrea, ICRA 2014: with one
  propeller of a quadrotor lost, the opposite one is turned off and the vehicle spins on the
  remaining pair). A rotor stopped on purpose is braked first to the failed rotor's thrust.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from trirotor.analysis.controllability import Linearization
from trirotor.analysis.equilibria import Equilibrium, vertical_in_body
from trirotor.analysis.failure import FailureAnalysis, Hover, analyze_failure
from trirotor.control.base import Controller, Law, Signals
from trirotor.control.lqr import lqr
from trirotor.control.references import Reference, SetPoint
from trirotor.control.relaxed_hover import BrysonLimits, _yaw_free, yaw_frame_state
from trirotor.errors import check_number
from trirotor.model.dynamics import EulerModel, QuaternionModel
from trirotor.model.reduced import YawReducedModel

__all__ = [
    "TRANSITION_LIMITS",
    "FrozenHovers",
    "RecoveryDesign",
    "ScheduledRecovery",
    "frozen_hovers",
    "recovery_hover",
]


def _corners(xp: Any, s: Any, nodes: Any) -> list[tuple[Any, Any]]:
    """(node index, weight) pairs of the piecewise-linear interpolation of s on ``nodes``
    (increasing; s clipped to them): the two ends of the interval holding s, or the one node."""
    if nodes.shape[0] == 1:
        return [(0, 1.0)]
    i = sum((xp.where(s >= node, 1, 0) for node in nodes[1:-1]), 0)  # s in [n_i, n_i+1]
    lo, hi = xp.take(nodes, i, mode="clip"), xp.take(nodes, i + 1, mode="clip")
    s = xp.clip(s, lo, hi)
    return [(i, (hi - s) / (hi - lo)), (i + 1, (s - lo) / (hi - lo))]


class ScheduledRecovery(Controller):
    """u = u*(p) - K(p) sat(r - r*(p)) - C s, gain-scheduled on p = (omega_z, sigma).

    r is the yaw-free state, s the rotors' absolute spin rates, omega_z the body's spin about its
    z axis (psi_dot at the level frozen hovers; a plain state, which keeps the traced law small)
    and sigma the stopped rotors' mean absolute spin (they coast down by their drag, J_p / D_p,
    while the body spins up over (J_z + sum_w J_p) / (d_r + sum_w D_p), w working). u*, r*, K
    are bilinear in p between the frozen hovers (:func:`frozen_hovers`): the four table entries
    at the corners of p's cell, read at computed indices (``xp.take``), so the fast path traces
    the law and its kernel reads those alone. sat clips each deviation to ``limit``. C brakes each
    rotor stopped on purpose to the failed rotors' lift-side speed h_i s_i: equal lift-side
    speeds give equal thrusts and, with both torques zero, stay equal, so C s vanishes once they
    match.
    """

    reference: Reference
    rates: Float[Array, " N"]
    """Spin-rate nodes psi_dot (rad/s), increasing."""
    speeds: Float[Array, " M"]
    """Stopped rotors' lift-side absolute spin nodes sigma = h_i s_i (rad/s), increasing."""
    K: Float[Array, "N M n r"]
    r_star: Float[Array, "N M r"]
    u_star: Float[Array, "N M n"]
    limit: Float[Array, " r"]
    axes: Float[Array, "n 3"]
    """Rotor axes a_i (body): s = Omega + A^T omega."""
    stopped: Float[Array, " n"]
    """sigma = stopped @ s: h_i / (number stopped) for each stopped rotor, else 0."""
    brake: Float[Array, "n n"]

    def schedule(self, xp: Any, rate: Any, sigma: Any) -> tuple[Any, Any, Any]:
        """(K, r*, u*) at spin ``rate`` and stopped-rotor speed ``sigma``."""
        N, M, n, r = self.K.shape
        tables = [t.reshape(N * M, -1) for t in (self.K, self.r_star, self.u_star)]
        K, r_star, u_star = (
            sum(
                a * b * xp.take(t, i * M + j, axis=0, mode="clip")
                for i, a in _corners(xp, rate, self.rates)
                for j, b in _corners(xp, sigma, self.speeds)
            )
            for t in tables
        )
        return K.reshape(n, r), r_star, u_star

    def law(self, xp: Any, t: Any, x: Any, signals: Signals) -> Law:
        r, r_dot = signals.reference(1)
        state, _, _ = yaw_frame_state(xp, x, r, r_dot)
        s = x[13:] + self.axes @ x[10:13]
        K, r_star, u_star = self.schedule(xp, x[12], self.stopped @ s)
        dr = xp.clip(state - r_star, -self.limit, self.limit)
        return Law(M=None, w=u_star - K @ dr - self.brake @ s, y=x[0:3] - r)


TRANSITION_LIMITS = BrysonLimits(position=1.0, velocity=3.0)
"""Bryson limits of the recovery at the lowest spin: looser in position and velocity than a
hover's, so that the position loop asks little tilt while the attitude is weakly controlled
(with a hover's 0.3 m and 1 m/s there, runs with a 100 ms detection delay diverge;
docs/failure.md)."""


@dataclass(frozen=True)
class RecoveryDesign:
    """The recovery law, the analysis it rests on, the hover it ends in and its table."""

    controller: ScheduledRecovery
    analysis: FailureAnalysis
    stopped: tuple[int, ...]
    """1-based rotors the law keeps at zero torque: the failed ones and any stopped on purpose
    (braked to the failed rotors' speed first)."""
    hover: Hover
    closed_loop_eigenvalues: np.ndarray
    """(N, M, k): the LQR's closed loop at each frozen hover of the table."""
    feedback_states: tuple[int, ...]
    """Yaw-free states the LQR feeds back (the spin rate is a parameter when spinning)."""

    @property
    def stable(self) -> bool:
        return bool(np.all(self.closed_loop_eigenvalues.real < 0))


@dataclass(frozen=True)
class FrozenHovers:
    """Frozen hovers on a grid (N spin rates, M stopped-rotor speeds) and their linearizations
    r_dot ~ A dr + B du of the yaw-free model (all states and inputs)."""

    r_star: np.ndarray
    """(N, M, 11 + n) yaw-free states."""
    u_star: np.ndarray
    """(N, M, n) torques (zero for stopped rotors)."""
    A: np.ndarray
    B: np.ndarray


@functools.partial(jax.jit, static_argnames=("working", "idle", "rows", "iterations"))
def _solve_frozen(
    reduced: YawReducedModel,
    x_h: Array,
    u_h: Array,
    yaw_rate: Array,
    rates: Array,
    speeds: Array,
    *,
    working: tuple[int, ...],
    idle: tuple[int, ...],
    rows: tuple[int, ...],
    iterations: int,
) -> tuple[Array, ...]:
    """Gauss-Newton for :func:`frozen_hovers` from the hover (x_h, u_h), vmapped over points;
    the unknowns are (phi, theta, working Omega, working tau), scaled by the hover's."""
    n, m = reduced.n_inputs, len(working)
    work, stop, rows_ = np.array(working), np.array(idle), np.array(rows)
    axes, lift = reduced.model.airframe.axes, reduced.model.airframe.handedness[stop]
    scale = jnp.concatenate([jnp.ones(2), jnp.abs(x_h[11 + work]), jnp.abs(u_h[work])])
    zeta0 = jnp.concatenate([x_h[6:8], jnp.sign(x_h[11 + work]), jnp.sign(u_h[work])])

    def point(zeta: Array, rate: Array, speed: Array) -> tuple[Array, Array]:
        z = scale * zeta
        omega = rate * vertical_in_body(z[0], z[1])
        r = jnp.zeros(len(x_h)).at[6:8].set(z[0:2]).at[10].set(rate)
        r = r.at[11 + work].set(z[2 : 2 + m]).at[11 + stop].set(lift * speed - axes[stop] @ omega)
        return r, jnp.zeros(n).at[work].set(z[2 + m :])

    def residual(zeta: Array, rate: Array, speed: Array) -> Array:
        return reduced.F(*point(zeta, rate, speed))[rows_]

    row_scale = jnp.linalg.norm(jax.jacfwd(residual)(zeta0, yaw_rate, 0.0), axis=1)

    def solve(rate: Array, speed: Array) -> tuple[Array, ...]:
        def step(_: int, zeta: Array) -> Array:
            f = residual(zeta, rate, speed) / row_scale
            J = jax.jacfwd(residual)(zeta, rate, speed) / row_scale[:, None]
            return zeta - jnp.linalg.pinv(J) @ f

        zeta = jax.lax.fori_loop(0, iterations, step, zeta0)
        r, u = point(zeta, rate, speed)
        A, B = jax.jacfwd(reduced.F, argnums=(0, 1))(r, u)
        return r, u, A, B, jnp.max(jnp.abs(residual(zeta, rate, speed) / row_scale))

    return jax.vmap(solve)(rates, speeds)


def frozen_hovers(
    model: QuaternionModel,
    stopped: Sequence[int],
    hover: Equilibrium,
    rates: np.ndarray,
    speeds: np.ndarray,
    *,
    iterations: int = 30,
) -> FrozenHovers:
    """The frozen hovers of the vehicle with rotors ``stopped`` (1-based) at each spin
    psi_dot = ``rates[i]`` and stopped-rotor lift-side absolute speed ``speeds[j]`` (each
    stopped rotor's absolute speed is its handedness times it): position held, tilt
    constant, working rotor speeds constant, every balance of the yaw-free model but the yaw
    rate's (when spinning) and the stopped rotors' spin-down, which are slow and left to run;
    with the yaw-free linearization at each. Solved by Gauss-Newton from ``hover`` (the end of
    the recovery), all points at once.

    Raises:
        ValueError: if a point does not solve (the point is named).
    """
    n = model.n_inputs
    working = tuple(i for i in range(n) if i + 1 not in stopped)
    spinning = abs(hover.yaw_rate) > 0
    rows = (3, 4, 5, 8, 9, *(() if spinning else (10,)), *(11 + i for i in working))
    P, S = np.meshgrid(rates, speeds, indexing="ij")
    R, U, A, B, res = _solve_frozen(
        _yaw_free(model),
        jnp.asarray(hover.reduced_state),
        jnp.asarray(hover.torques),
        jnp.asarray(hover.yaw_rate),
        jnp.asarray(P.ravel()),
        jnp.asarray(S.ravel()),
        working=working,
        idle=tuple(i - 1 for i in sorted(stopped)),
        rows=rows,
        iterations=iterations,
    )
    bad = np.flatnonzero(~(np.asarray(res) < 1e-9))
    if len(bad):
        k = bad[0]
        raise ValueError(
            f"rates, speeds: no frozen hover at psi_dot = {P.ravel()[k]:.4g} rad/s, stopped "
            f"rotors at {S.ravel()[k]:.4g} rad/s (scaled residual {float(res[k]):.3g})"
        )
    shape = P.shape
    return FrozenHovers(*(np.asarray(v).reshape(*shape, *v.shape[1:]) for v in (R, U, A, B)))


def recovery_hover(
    model: EulerModel | QuaternionModel,
    failed: Sequence[int],
    reference: Reference | None = None,
    *,
    limits: BrysonLimits | None = None,
    start: BrysonLimits | None = None,
    saturation: float = 1.0,
    analysis: FailureAnalysis | None = None,
    rate_nodes: int = 8,
    speed_nodes: int = 4,
    match_time: float = 0.02,
) -> RecoveryDesign:
    """The gain-scheduled recovery of the vehicle with rotors ``failed`` (1-based) stopped.

    From the analysis' hover (spin psi_dot*) the table holds the frozen hovers at ``rate_nodes``
    spins geometrically spaced from psi_dot* / 256 to psi_dot* (one node, psi_dot = 0, at rest)
    and ``speed_nodes`` stopped-rotor speeds from 0 to the speed that carries m g / n, each with
    the LQR of the yaw-free linearization there: working rotors only, the stopped rotors' speeds
    and (spinning) the yaw rate left out of the state. Its Bryson limits are
    start^(1 - f) limits^f, f going linearly in the spin from 0 at the lowest node to 1 at
    psi_dot* (``start`` defaults to :data:`TRANSITION_LIMITS`, ``limits`` to a hover's; at rest
    there is no transition and ``limits`` holds throughout: with ``start`` the hexarotor's hold
    error is 5 times larger, docs/failure.md). Each state deviation fed back is clipped to
    ``saturation`` times its ``start`` limit (``limits`` at rest); rotors
    stopped on purpose are braked to the failed rotors' lift-side speed over ``match_time``
    seconds. The hover is the analysis' :attr:`~trirotor.analysis.failure.FailureAnalysis.recovery`
    (at rest where one with margin remains, possibly with zero-thrust rotors stopped).

    Raises:
        ValueError: if no stabilizable hover with positive thrust margin remains, even with
            the zero-thrust rotors stopped, or a frozen hover does not solve or is not
            stabilizable.
    """
    limits, start = limits or BrysonLimits(), start or TRANSITION_LIMITS
    check_number(match_time, "match_time", low=0.0, low_open=True)
    a = analysis or analyze_failure(model, failed)
    chosen = a.recovery
    if chosen is None:
        raise ValueError(f"failed {list(a.failed)}: no hover to recover to: {a.summary}")
    hover, stopped = chosen.flown, chosen.failed
    eq = hover.equilibrium
    q = model.quaternion()
    af = q.airframe
    n = q.n_inputs
    working = np.array([i for i in range(n) if i + 1 not in stopped])
    spinning = abs(eq.yaw_rate) > 0
    top = abs(eq.yaw_rate)
    rates = (
        np.sort(np.sign(eq.yaw_rate) * np.geomspace(top / 256, top, rate_nodes))
        if spinning
        else np.zeros(1)
    )
    thrust_k = np.asarray(af.thrust_coefficients)[np.array(stopped) - 1]
    share = float(np.max(np.sqrt(float(af.mass * af.gravity) / (n * thrust_k))))
    speeds = np.linspace(0.0, share, speed_nodes)
    frozen = frozen_hovers(q, stopped, eq, rates, speeds)
    R, U = frozen.r_star, frozen.u_star
    reduced = _yaw_free(q)
    A, B = frozen.A.reshape(-1, *frozen.A.shape[2:]), frozen.B.reshape(-1, *frozen.B.shape[2:])
    states = np.array([*range(10 if spinning else 11), *(11 + working)])
    hover_speed = float(np.max(np.abs(eq.rotor_speeds)))
    tau = limits.torque_fraction * max(float(np.max(np.abs(eq.torques[working]))), 1e-12)
    first, last = (
        1 / np.sqrt(np.diag(b.Q(hover_speed, n))) for b in (start if spinning else limits, limits)
    )
    K = np.zeros((R.shape[0] * R.shape[1], n, R.shape[-1]))
    eigenvalues = []
    for k, (A_k, B_k) in enumerate(zip(A, B, strict=True)):
        f = (rates[k // len(speeds)] - rates[0]) / max(rates[-1] - rates[0], 1e-300)
        Q = np.diag(1 / (first ** (1 - f) * last**f)[states] ** 2)
        lin = Linearization(
            A=A_k[np.ix_(states, states)],
            B=B_k[np.ix_(states, working)],
            x0=R.reshape(-1, R.shape[-1])[k, states],
            u0=U.reshape(-1, n)[k, working],
            state_names=tuple(reduced.state_names[i] for i in states),
            input_names=tuple(reduced.input_names[i] for i in working),
            state_scale=np.ones(len(states)),
        )
        try:
            lq = lqr(lin, Q=Q, R=np.eye(len(working)) / tau**2)
        except ValueError as exc:
            raise ValueError(
                f"failed {list(stopped)}: not stabilizable at the frozen hover "
                f"{np.unravel_index(k, R.shape[:2])}: {exc}"
            ) from None
        K[np.ix_([k], working, states)] = lq.K
        eigenvalues.append(lq.closed_loop_eigenvalues)
    on_purpose = [i - 1 for i in stopped if i not in a.failed]
    lost = np.array(a.failed) - 1
    lift = np.asarray(af.handedness)
    brake = np.zeros((n, n))
    for j in on_purpose:
        gain = float(af.spin_inertias[j]) / match_time
        brake[j, j] = gain
        brake[j, lost] -= gain * lift[j] * lift[lost] / len(lost)
    N, M = len(rates), len(speeds)
    controller = ScheduledRecovery(
        reference=reference or SetPoint([0.0, 0.0, 0.0]),
        rates=jnp.asarray(rates),
        speeds=jnp.asarray(speeds),
        K=jnp.asarray(K.reshape(N, M, n, -1)),
        r_star=jnp.asarray(R),
        u_star=jnp.asarray(U),
        limit=jnp.asarray(saturation * first),
        axes=jnp.asarray(af.axes),
        stopped=jnp.asarray(lift * np.isin(np.arange(n), np.array(stopped) - 1) / len(stopped)),
        brake=jnp.asarray(brake),
    )
    return RecoveryDesign(
        controller, a, stopped, hover, np.array(eigenvalues).reshape(N, M, -1), tuple(states)
    )
