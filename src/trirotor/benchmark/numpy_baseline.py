"""The trirotor and its benchmark control laws in plain numpy: the baseline a user would write.

The vehicle (:class:`NumpyVehicle`) is the quaternion form of :class:`trirotor.QuaternionModel`
(13 + n states ``[xi, xi_dot, e, omega_r, Omega]``, e scalar first, body to inertial, omega_r in
body axes, Omega relative to the body), written directly from the Newton-Euler equations with the
parameters of an :class:`~trirotor.model.airframe.Airframe`. With A = [a_1 ... a_n], s = Omega +
A^T omega
the absolute spin rates, F_i = h_i k_i Omega_i |Omega_i| and H = J_r omega + A J_p s:

    m xi_ddot     = R A F - m g e_z
    J_r omega_dot = sum_i r_i x a_i F_i - D_r omega - omega x H - c A tau  (+ A d if relative)
    J_p Omega_dot = tau - d - J_p A^T omega_dot,   d = D_p s (absolute) or D_p Omega (relative)
    e_dot         = 1/2 E(e) omega - (e^T e - 1) e

with c = 1 (physical reaction) or 2 (the paper's Eq. 2). Nothing here uses JAX.

The control laws are numpy ports of the two closed loops of the benchmark scenarios, built from
the designed JAX controllers (their gains are read, the law is evaluated here):

- :class:`NumpyOutputZeroing` (``h2-spiral``): u = alpha^-1 (-K sigma - beta) for h = xi - r(t),
  relative degree (3, 3, 3), with alpha and beta derived by hand instead of by autodiff:

      y''  = R A F(Omega) / m - g e_z - r''
      y''' = (R [omega]x A F + R A F'(Omega) Omega_dot) / m - r''',
      F'(Omega) = diag(2 h_i k_i |Omega_i|),
      alpha = R A F'(Omega) B_Omega / m,
      beta = (R (omega x A F) + R A F'(Omega) f_Omega) / m - r'''

  (B_Omega, the rotor rows of g, is constant; f_Omega is the rotor rows of the drift.) The
  quaternion enters only through R(e / |e|), which is homogeneous of degree 0 in e, so the
  norm-restoring term of e_dot contributes nothing and dR/dt = R [omega]x holds off the unit
  sphere too: the formulas are exact for the model's f, not only on |e| = 1.
- :class:`NumpyRelaxedHover` (``relaxed-hover-move``): u = u* - K carrot(r - r*), r the yaw-free
  state of :func:`trirotor.control.relaxed_hover.yaw_frame_state`.

References (:func:`reference_jet`) are evaluated with their first three time derivatives in
closed form.

Integrators: :func:`rk4` (plain Python loop, the step times of the reference simulator's fixed-step
"rk4") and :func:`integrate_solve_ivp` (:func:`scipy.integrate.solve_ivp`, split at the
reference's switch times).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.integrate

from trirotor.control.output_zeroing import OutputZeroing, PositionOutput
from trirotor.control.references import Circle, Reference, SetPoint, Spiral, Switched
from trirotor.control.relaxed_hover import RelaxedHover
from trirotor.model.airframe import Airframe
from trirotor.model.dynamics import RotorcraftModel
from trirotor.simulation.steps import fixed_step_grid

__all__ = [
    "ClosedLoop",
    "NumpyOutputZeroing",
    "NumpyRelaxedHover",
    "NumpyVehicle",
    "SolveIvpResult",
    "closed_loop",
    "integrate_solve_ivp",
    "numpy_law",
    "reference_jet",
    "rk4",
    "rotation_matrix",
]

Jet = Callable[[float], np.ndarray]
"""t -> (4, 3) array [r, r', r'', r'''] of a position reference."""


# --------------------------------------------------------------------------- kinematics


def rotation_matrix(e: np.ndarray) -> np.ndarray:
    """Body-to-inertial rotation matrix of e / |e| (scalar first)."""
    w, x, y, z = e.tolist()
    s = 2.0 / (w * w + x * x + y * y + z * z)
    return np.array(
        [
            [1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
            [s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x)],
            [s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y)],
        ]
    )


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az = a.tolist()
    bx, by, bz = b.tolist()
    return np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])


# --------------------------------------------------------------------------- the vehicle


class NumpyVehicle:
    """Right-hand side x_dot = F(x, u) of the quaternion model, in numpy (see module doc).

    Args:
        airframe: the vehicle's parameters.
        reaction: ``"physical"`` or ``"paper"`` (as :class:`trirotor.QuaternionModel`).
        rotor_drag: ``"absolute"`` or ``"relative"``.
    """

    def __init__(
        self,
        airframe: Airframe,
        *,
        reaction: str = "physical",
        rotor_drag: str = "absolute",
    ):
        if reaction not in ("physical", "paper"):
            raise ValueError(f"reaction: must be 'physical' or 'paper', got {reaction!r}")
        if rotor_drag not in ("absolute", "relative"):
            raise ValueError(f"rotor_drag: must be 'absolute' or 'relative', got {rotor_drag!r}")
        af = airframe
        self.airframe = af
        self.reaction = reaction
        self.rotor_drag = rotor_drag
        self.n = af.n_rotors
        self.mass = float(af.mass)
        self.gravity_vector = np.array([0.0, 0.0, float(af.gravity)])
        self.J = np.array(af.inertia, dtype=float)
        self.J_inv = np.linalg.inv(self.J)
        self.D_r = np.array(af.body_drag, dtype=float)
        self.axes = np.array(af.axes, dtype=float)  # n x 3, row i = a_i  (= A^T)
        self.A = np.ascontiguousarray(self.axes.T)  # 3 x n
        positions = np.array(af.positions, dtype=float)
        self.arm_moments = np.ascontiguousarray(np.cross(positions, self.axes).T)  # 3 x n
        self.thrust_gain = np.array(af.handedness * af.thrust_coefficients, dtype=float)
        self.J_p = np.array(af.spin_inertias, dtype=float)
        self.D_p = np.array(af.rotor_drags, dtype=float)
        self.absolute_drag = rotor_drag == "absolute"
        c = 2.0 if reaction == "paper" else 1.0
        self.reaction_factor = c
        # The input enters linearly with constant matrices (the rows of g(x)).
        self.B_omega = -c * self.J_inv @ self.A  # 3 x n
        self.B_Omega = np.diag(1.0 / self.J_p) - self.axes @ self.B_omega  # n x n

    @classmethod
    def from_model(cls, model: RotorcraftModel) -> NumpyVehicle:
        """The numpy twin of a trirotor model (its airframe and conventions)."""
        return cls(model.airframe, reaction=model.reaction, rotor_drag=model.rotor_drag)

    @property
    def n_states(self) -> int:
        return 13 + self.n

    def drift(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """(R, A F, omega_dot drift, Omega_dot drift, thrusts F) at x, the parts the laws need."""
        omega = x[10:13]
        Omega = x[13:]
        R = rotation_matrix(x[6:10])
        s = Omega + self.axes @ omega
        thrust = self.thrust_gain * Omega * np.abs(Omega)
        H = self.J @ omega + self.A @ (self.J_p * s)
        moment = self.arm_moments @ thrust - self.D_r @ omega - _cross(omega, H)
        if self.absolute_drag:
            d = self.D_p * s
        else:
            d = self.D_p * Omega
            moment = moment + self.A @ d
        omega_dot = self.J_inv @ moment
        Omega_dot = -d / self.J_p - self.axes @ omega_dot
        return R, self.A @ thrust, omega_dot, Omega_dot, thrust

    def F(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x_dot = f(x) + g(x) u for motor torques u (N m)."""
        R, AF, omega_dot, Omega_dot, _ = self.drift(x)
        e = x[6:10]
        w0, w1, w2, w3 = e.tolist()
        p, q, r = x[10:13].tolist()
        k = w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3 - 1.0
        out = np.empty(13 + self.n)
        out[0:3] = x[3:6]
        out[3:6] = R @ AF / self.mass - self.gravity_vector
        # e_dot = 1/2 E(e) omega - (e^T e - 1) e  (paper Eq. 20)
        out[6] = 0.5 * (-w1 * p - w2 * q - w3 * r) - k * w0
        out[7] = 0.5 * (w0 * p - w3 * q + w2 * r) - k * w1
        out[8] = 0.5 * (w3 * p + w0 * q - w1 * r) - k * w2
        out[9] = 0.5 * (-w2 * p + w1 * q + w0 * r) - k * w3
        out[10:13] = omega_dot + self.B_omega @ u
        out[13:] = Omega_dot + self.B_Omega @ u
        return out

    def affine(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f(x), g(x)) of x_dot = f(x) + g(x) u."""
        f = self.F(x, np.zeros(self.n))
        g = np.zeros((self.n_states, self.n))
        g[10:13] = self.B_omega
        g[13:] = self.B_Omega
        return f, g


# --------------------------------------------------------------------------- references


def _polar_jet(A: Sequence[float], W: float, t: float) -> np.ndarray:
    """Derivatives 0..3 of (A(t) cos Wt, -A(t) sin Wt) from those of A (Leibniz)."""
    A0, A1, A2, A3 = A
    c, s = math.cos(W * t), math.sin(W * t)
    W2, W3 = W * W, W * W * W
    x = (
        A0 * c,
        A1 * c - A0 * W * s,
        A2 * c - 2.0 * A1 * W * s - A0 * W2 * c,
        A3 * c - 3.0 * A2 * W * s - 3.0 * A1 * W2 * c + A0 * W3 * s,
    )
    y = (
        -A0 * s,
        -(A1 * s + A0 * W * c),
        -(A2 * s + 2.0 * A1 * W * c - A0 * W2 * s),
        -(A3 * s + 3.0 * A2 * W * c - 3.0 * A1 * W2 * s - A0 * W3 * c),
    )
    return np.array([[x[k], y[k], 0.0] for k in range(4)])


def reference_jet(reference: Reference) -> Jet:
    """t -> [r(t), r'(t), r''(t), r'''(t)] (4 x 3), in closed form, for the shipped references.

    Supports :class:`SetPoint`, :class:`Spiral` (paper Eq. 44-45), :class:`Circle` and
    :class:`Switched` (step or minimum jerk) of them; anything else raises TypeError.
    """
    if isinstance(reference, SetPoint):
        jet = np.zeros((4, 3))
        jet[0] = np.asarray(reference.position, dtype=float)
        return lambda t: jet
    if isinstance(reference, Spiral | Circle):
        center = np.asarray(reference.center, dtype=float)
        W = 2.0 * math.pi * float(reference.frequency)
        radius = float(reference.radius)
        if isinstance(reference, Circle):

            def circle(t: float) -> np.ndarray:
                jet = _polar_jet((radius, 0.0, 0.0, 0.0), W, t)
                jet[0] += center
                return jet

            return circle
        k = 2.0 / math.pi * radius / 2.0
        rho, delta = float(reference.rho), float(reference.delta)

        def spiral(t: float) -> np.ndarray:
            v = rho * (t - delta)
            q = 1.0 + v * v
            A = (
                -k * math.atan(v) + radius / 2.0,
                -k * rho / q,
                2.0 * k * rho * rho * v / (q * q),
                2.0 * k * rho**3 * (1.0 - 3.0 * v * v) / (q * q * q),
            )
            jet = _polar_jet(A, W, t)
            jet[0] += center
            return jet

        return spiral
    if isinstance(reference, Switched):
        before, after = reference_jet(reference.before), reference_jet(reference.after)
        t_switch = float(reference.time)
        if reference.shaping == "step":
            return lambda t: before(t) if t < t_switch else after(t)
        D = float(reference.duration)

        def blended(t: float) -> np.ndarray:
            u = (t - t_switch) / D
            b, a = before(t), after(t)
            if u <= 0.0:
                return b
            if u >= 1.0:
                return a
            # s(u) = 10 u^3 - 15 u^4 + 6 u^5 and its t-derivatives (du/dt = 1/D).
            s = (
                u**3 * (10.0 - 15.0 * u + 6.0 * u * u),
                (30.0 * u * u - 60.0 * u**3 + 30.0 * u**4) / D,
                (60.0 * u - 180.0 * u * u + 120.0 * u**3) / D**2,
                (60.0 - 360.0 * u + 360.0 * u * u) / D**3,
            )
            diff = a - b
            jet = b.copy()
            binomial = ((1,), (1, 1), (1, 2, 1), (1, 3, 3, 1))
            for n in range(4):
                for j in range(n + 1):
                    jet[n] += binomial[n][j] * s[j] * diff[n - j]
            return jet

        return blended
    raise TypeError(
        f"reference: no closed-form jet for {type(reference).__name__}; supported are "
        "SetPoint, Spiral, Circle and Switched"
    )


# --------------------------------------------------------------------------- control laws


class NumpyOutputZeroing:
    """u = alpha^-1 (-K sigma - beta) for h = xi - r(t), relative degree (3, 3, 3) (module doc).

    Args:
        vehicle: the plant the law was designed on.
        K: (3, 9) gain on sigma = [h_x, h_x', h_x'', h_y, ..., h_z''].
        reference: the target (:func:`reference_jet` must support it).
    """

    def __init__(self, vehicle: NumpyVehicle, K: np.ndarray, reference: Reference):
        if vehicle.n != 3:
            raise ValueError(f"vehicle: the position output needs 3 rotors, got {vehicle.n}")
        self.vehicle = vehicle
        self.K = np.array(K, dtype=float)
        if self.K.shape != (3, 9):
            raise ValueError(f"K: expected shape (3, 9), got {self.K.shape}")
        self.reference = reference
        self.jet = reference_jet(reference)

    @classmethod
    def from_jax(cls, controller: OutputZeroing) -> NumpyOutputZeroing:
        """Port a designed :class:`~trirotor.control.OutputZeroing` (position output)."""
        if not isinstance(controller.output, PositionOutput):
            raise TypeError("controller: only the position output h = xi - r(t) is ported")
        if tuple(controller.degrees) != (3, 3, 3):
            raise ValueError(
                f"controller: expected relative degree (3, 3, 3), got {controller.degrees}"
            )
        return cls(
            NumpyVehicle.from_model(controller.model),
            np.asarray(controller.K),
            controller.output.reference,
        )

    def terms(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(sigma (9,), alpha (3, 3), beta (3,)) at (t, x)."""
        v = self.vehicle
        R, AF, _, Omega_dot, _ = v.drift(x)
        r = self.jet(float(t))
        m = v.mass
        y0 = x[0:3] - r[0]
        y1 = x[3:6] - r[1]
        y2 = R @ AF / m - v.gravity_vector - r[2]
        sigma = np.stack([y0, y1, y2], axis=1).ravel()
        dF = 2.0 * v.thrust_gain * np.abs(x[13:])  # dF/dOmega (diagonal)
        RA = R @ v.A
        beta = (R @ _cross(x[10:13], AF) + RA @ (dF * Omega_dot)) / m - r[3]
        alpha = (RA * dF) @ v.B_Omega / m
        return sigma, alpha, beta

    def alpha_beta(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """alpha and beta of y''' = beta + alpha u."""
        _, alpha, beta = self.terms(t, x)
        return alpha, beta

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        sigma, alpha, beta = self.terms(t, x)
        return np.linalg.solve(alpha, -self.K @ sigma - beta)


class NumpyRelaxedHover:
    """u = u* - K carrot(r - r*), r the 14-state yaw-free state relative to the target.

    r = [Rz^T (xi - r), Rz^T (xi_dot - r'), phi, theta, phi_dot, theta_dot, psi_dot, Omega], ZYX
    Euler angles of e / |e|; the position error is clipped to ``max_error`` metres.
    """

    def __init__(
        self,
        K: np.ndarray,
        r_star: np.ndarray,
        u_star: np.ndarray,
        max_error: float,
        reference: Reference,
    ):
        self.K = np.array(K, dtype=float)
        self.r_star = np.array(r_star, dtype=float)
        self.u_star = np.array(u_star, dtype=float)
        self.max_error = float(max_error)
        self.reference = reference
        self.jet = reference_jet(reference)

    @classmethod
    def from_jax(cls, controller: RelaxedHover) -> NumpyRelaxedHover:
        """Port a designed :class:`~trirotor.control.relaxed_hover.RelaxedHover`."""
        return cls(
            np.asarray(controller.K),
            np.asarray(controller.r_star),
            np.asarray(controller.u_star),
            controller.max_error,
            controller.reference,
        )

    def yaw_frame_state(self, t: float, x: np.ndarray) -> np.ndarray:
        """The yaw-free state r (as :func:`trirotor.control.relaxed_hover.yaw_frame_state`)."""
        w, a, b, c = x[6:10].tolist()
        norm = math.sqrt(w * w + a * a + b * b + c * c)
        w, a, b, c = w / norm, a / norm, b / norm, c / norm
        phi = math.atan2(2.0 * (w * a + b * c), 1.0 - 2.0 * (a * a + b * b))
        theta = math.asin(min(1.0, max(-1.0, 2.0 * (w * b - c * a))))
        psi = math.atan2(2.0 * (w * c + a * b), 1.0 - 2.0 * (b * b + c * c))
        p, q, r = x[10:13].tolist()
        sf, cf = math.sin(phi), math.cos(phi)
        tt, ct = math.tan(theta), math.cos(theta)
        eta_dot = (
            p + sf * tt * q + cf * tt * r,
            cf * q - sf * r,
            (sf * q + cf * r) / ct,
        )
        jet = self.jet(float(t))
        cp, sp = math.cos(psi), math.sin(psi)
        Rt = np.array([[cp, sp, 0.0], [-sp, cp, 0.0], [0.0, 0.0, 1.0]])
        out = np.empty(11 + len(x) - 13)
        out[0:3] = Rt @ (x[0:3] - jet[0])
        out[3:6] = Rt @ (x[3:6] - jet[1])
        out[6:8] = (phi, theta)
        out[8:11] = eta_dot
        out[11:] = x[13:]
        return out

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        dr = self.yaw_frame_state(t, x) - self.r_star
        e = dr[0:3]
        norm = math.sqrt(float(e @ e))
        scale = min(1.0, self.max_error / max(norm, 1e-300))
        dr[0:3] = scale * e
        return self.u_star - self.K @ dr


def numpy_law(controller: Any) -> NumpyOutputZeroing | NumpyRelaxedHover:
    """The numpy port of a designed JAX controller (output zeroing or relaxed hover)."""
    if isinstance(controller, OutputZeroing):
        return NumpyOutputZeroing.from_jax(controller)
    if isinstance(controller, RelaxedHover):
        return NumpyRelaxedHover.from_jax(controller)
    raise TypeError(f"controller: no numpy port of {type(controller).__name__}")


# --------------------------------------------------------------------------- closed loop


@dataclass(frozen=True)
class ClosedLoop:
    """x_dot = F(x, law(t, x)) as a plain function of (t, x)."""

    vehicle: NumpyVehicle
    law: Callable[[float, np.ndarray], np.ndarray] | None

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The law's jump times (its reference's), where the right-hand side is discontinuous."""
        return () if self.law is None else self.law.reference.jump_times()

    def torques(self, t: float, x: np.ndarray) -> np.ndarray:
        if self.law is None:
            return np.zeros(self.vehicle.n)
        return self.law(t, x)

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        return self.vehicle.F(x, self.torques(t, x))


def closed_loop(plant: RotorcraftModel, controller: Any | None) -> ClosedLoop:
    """The numpy closed loop of a trirotor plant and a designed JAX controller (or None)."""
    vehicle = NumpyVehicle.from_model(plant)
    return ClosedLoop(vehicle, None if controller is None else numpy_law(controller))


# --------------------------------------------------------------------------- integrators


def rk4(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    x0: np.ndarray,
    t_span: tuple[float, float],
    dt: float,
    *,
    save_every: int = 1,
    breakpoints: Sequence[float] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """Classic fixed-step RK4 in a plain Python loop; (ts, xs) every ``save_every`` grid steps.

    The steps are the reference simulator's (:func:`trirotor.simulation.steps.fixed_step_grid`):
    diffrax's
    constant step size, with each breakpoint t_j in (t0, t1] (a jump of the right-hand side)
    approached from the left by a step ending one ulp before it, and a one-ulp step onto it. The
    results equal ``simulate(..., solver="rk4")`` to rounding. The last state is always saved.
    """
    t0, t1 = float(t_span[0]), float(t_span[1])
    if not (dt > 0 and t1 > t0):
        raise ValueError(f"need dt > 0 and t1 > t0, got dt={dt!r}, t_span={t_span!r}")
    jumps = np.array(sorted(b for b in breakpoints if t0 < b <= t1), dtype=float)
    grid = fixed_step_grid(t0, t1, dt, jumps)
    uniform = set(fixed_step_grid(t0, t1, dt).tolist()[::save_every])
    x = np.array(x0, dtype=float)
    ts, xs = [t0], [x.copy()]
    for t, t_next in itertools.pairwise(grid.tolist()):
        h = t_next - t
        k1 = rhs(t, x)
        k2 = rhs(t + 0.5 * h, x + (0.5 * h) * k1)
        k3 = rhs(t + 0.5 * h, x + (0.5 * h) * k2)
        k4 = rhs(t_next, x + h * k3)
        x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        if t_next in uniform or t_next == t1:
            ts.append(t_next)
            xs.append(x)
    return np.array(ts), np.array(xs)


@dataclass(frozen=True)
class SolveIvpResult:
    """Output of :func:`integrate_solve_ivp`."""

    t: np.ndarray
    x: np.ndarray
    nfev: int
    success: bool
    message: str
    wall_time: float


def integrate_solve_ivp(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    x0: np.ndarray,
    t_span: tuple[float, float],
    *,
    t_eval: np.ndarray,
    method: str = "DOP853",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    breakpoints: Sequence[float] = (),
) -> SolveIvpResult:
    """:func:`scipy.integrate.solve_ivp` over ``t_span``, restarted at each breakpoint.

    A step in the reference makes the right-hand side discontinuous; restarting there is what a
    careful scipy user does (the error controller would otherwise crawl across it). A segment
    ends one ulp before its breakpoint, so no stage evaluates the law past it, and the next
    starts on it. The states are returned at the ``t_eval`` times reached; the wall time covers
    the integration only.
    """
    t0, t1 = float(t_span[0]), float(t_span[1])
    t_eval = np.asarray(t_eval, dtype=float)
    edges = [t0, *sorted(b for b in breakpoints if t0 < b < t1), t1]
    x = np.array(x0, dtype=float)
    ts, xs, nfev, ok, messages = [], [], 0, True, []
    start = time.perf_counter()
    for a, b in itertools.pairwise(edges):
        upper = t_eval <= b if b == t1 else t_eval < b
        inside = t_eval[(t_eval >= a) & upper]
        end = b if b == t1 else float(np.nextafter(b, -math.inf))
        with_end = inside if len(inside) and inside[-1] == end else np.append(inside, end)
        sol = scipy.integrate.solve_ivp(
            rhs, (a, end), x, method=method, rtol=rtol, atol=atol, t_eval=with_end
        )
        nfev += int(sol.nfev)
        ok = ok and bool(sol.success)
        messages.append(sol.message)
        if not sol.success:
            break
        ts.append(sol.t[: len(inside)])
        xs.append(sol.y.T[: len(inside)])
        x = sol.y[:, -1]
    wall = time.perf_counter() - start
    return SolveIvpResult(
        t=np.concatenate(ts),
        x=np.concatenate(xs),
        nfev=nfev,
        success=ok,
        message="; ".join(dict.fromkeys(messages)),
        wall_time=wall,
    )
