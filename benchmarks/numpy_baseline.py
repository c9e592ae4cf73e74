"""The benchmark control laws in plain numpy, and their closed loops with the numpy vehicle.

The vehicle (:class:`~benchmarks.numpy_model.NumpyVehicle`) and the integrators
(:func:`~benchmarks.numpy_model.rk4`, :func:`~benchmarks.numpy_model.integrate_solve_ivp`) are in
:mod:`benchmarks.numpy_model`; nothing here uses JAX.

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
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.numpy_model import NumpyVehicle
from benchmarks.numpy_model import cross as _cross
from trirotor.control.output_zeroing import OutputZeroing
from trirotor.control.outputs import PositionOutput
from trirotor.control.references import Circle, Reference, SetPoint, Spiral, Switched
from trirotor.control.relaxed_hover import RelaxedHover
from trirotor.model.dynamics import RotorcraftModel

__all__ = [
    "ClosedLoop",
    "NumpyOutputZeroing",
    "NumpyRelaxedHover",
    "closed_loop",
    "numpy_law",
    "reference_jet",
]

Jet = Callable[[float], np.ndarray]
"""t -> (4, 3) array [r, r', r'', r'''] of a position reference."""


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
