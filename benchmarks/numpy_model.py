"""The trirotor in plain numpy, and two ways to integrate it: the baseline a user would write.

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

Integrators: :func:`rk4` (plain Python loop, the step times of the reference simulator's fixed-step
"rk4") and :func:`integrate_solve_ivp` (:func:`scipy.integrate.solve_ivp`, split at the
reference's switch times).

The benchmark's control laws in numpy, and the closed loops, are in
:mod:`benchmarks.numpy_baseline`.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.integrate

from trirotor.model.airframe import Airframe
from trirotor.model.dynamics import RotorcraftModel
from trirotor.simulation.steps import fixed_step_grid

__all__ = [
    "NumpyVehicle",
    "SolveIvpResult",
    "cross",
    "integrate_solve_ivp",
    "rk4",
    "rotation_matrix",
]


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


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (cheaper than np.cross for a single pair)."""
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
        moment = self.arm_moments @ thrust - self.D_r @ omega - cross(omega, H)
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
