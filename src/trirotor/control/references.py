"""Position references for output zeroing (paper Eq. 43-45, Sec. 4.3).

A reference is a frozen pytree whose ``target(xp, t)`` is written once against an array
namespace (:mod:`trirotor.model.algebra`): ``__call__(t)`` runs it in JAX, where the laws take its
time derivatives by autodiff, and the fast path traces it into sympy and generates its derivatives
(:mod:`trirotor.simulation.fast.references`).
"""

from __future__ import annotations

import abc
from typing import Any, Literal

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from trirotor.errors import InputError, check_number

__all__ = ["Circle", "Reference", "SetPoint", "Spiral", "Switched", "spiral_radius"]


class Reference(eqx.Module):
    """A position target r(t) (m) in the inertial frame."""

    @abc.abstractmethod
    def target(self, xp: Any, t: Any) -> Any:
        """The target position at time t (s), in the array namespace ``xp``."""

    def __call__(self, t: Array) -> Float[Array, 3]:
        """The target position at time t (s)."""
        return self.target(jnp, t)

    def jump_times(self) -> tuple[float, ...]:
        """Times (s) where r or one of its first three derivatives jumps (none: smooth).

        Output zeroing feeds r''' forward (paper Eq. 34-35), so its torques jump there; the
        simulators step onto these times instead of across them (:mod:`trirotor.simulation.steps`).
        """
        return ()


class SetPoint(Reference):
    """A fixed target (the paper's h1, Eq. 43)."""

    position: Float[Array, 3]

    def __init__(self, position):
        self.position = jnp.asarray(position, dtype=float)

    def target(self, xp: Any, t: Any) -> Any:
        return self.position + 0.0 * t


def spiral_radius(t: Array, radius: Array, rho: Array, delta: Array, xp: Any = jnp) -> Array:
    """A(t) = -k (2/pi) atan(rho (t - delta)) + k with k = r_o / 2 (paper Eq. 45)."""
    k = radius / 2.0
    return -k * (2.0 / xp.pi) * xp.arctan(rho * (t - delta)) + k


class Spiral(Reference):
    """Target circling the centre with a radius that shrinks by Eq. 45 (the paper's h2, Eq. 44).

    r(t) = centre + [A(t) cos(2 pi f t), -A(t) sin(2 pi f t), 0].
    """

    center: Float[Array, 3]
    radius: Float[Array, ""]
    frequency: Float[Array, ""]
    rho: Float[Array, ""]
    delta: Float[Array, ""]

    def __init__(self, center, radius=0.5, frequency=0.2, rho=0.5, delta=10.0):
        self.center = jnp.asarray(center, dtype=float)
        self.radius = jnp.asarray(radius, dtype=float)
        self.frequency = jnp.asarray(frequency, dtype=float)
        self.rho = jnp.asarray(rho, dtype=float)
        self.delta = jnp.asarray(delta, dtype=float)

    def target(self, xp: Any, t: Any) -> Any:
        A = spiral_radius(t, self.radius, self.rho, self.delta, xp)
        w = 2.0 * xp.pi * self.frequency * t
        return self.center + xp.stack([A * xp.cos(w), -A * xp.sin(w), 0.0 * t])


class Circle(Reference):
    """Uniform circle at constant height (the paper's h3, Sec. 4.3).

    r(t) = centre + [A cos(2 pi f t), -A sin(2 pi f t), 0].
    """

    center: Float[Array, 3]
    radius: Float[Array, ""]
    frequency: Float[Array, ""]

    def __init__(self, center, radius=0.5, frequency=0.2):
        self.center = jnp.asarray(center, dtype=float)
        self.radius = jnp.asarray(radius, dtype=float)
        self.frequency = jnp.asarray(frequency, dtype=float)

    def target(self, xp: Any, t: Any) -> Any:
        w = 2.0 * xp.pi * self.frequency * t
        return self.center + self.radius * xp.stack([xp.cos(w), -xp.sin(w), 0.0 * t])


class Switched(Reference):
    """``before`` until ``time``, then ``after`` (the paper switches [0,0,0] -> [20,25,30] at 50 s).

    ``shaping="step"`` switches at once, as the paper does (a step in a relative-degree-3 output);
    ``"minimum_jerk"`` blends with s = 10 u^3 - 15 u^4 + 6 u^5, u = (t - time) / duration, for
    0 <= u < 1 (s = 0 before, 1 after). At the switch time itself the target is the one after.
    """

    before: Reference
    after: Reference
    time: Float[Array, ""]
    duration: Float[Array, ""]
    shaping: Literal["step", "minimum_jerk"] = eqx.field(static=True)

    def __init__(self, before, after, time, *, shaping="step", duration=10.0):
        if shaping not in ("step", "minimum_jerk"):
            raise InputError(f"shaping: must be 'step' or 'minimum_jerk', got {shaping!r}")
        check_number(duration, "duration (s)", low=0.0, low_open=True)
        self.before, self.after = before, after
        self.time = jnp.asarray(time, dtype=float)
        self.duration = jnp.asarray(duration, dtype=float)
        self.shaping = shaping

    def target(self, xp: Any, t: Any) -> Any:
        return self.combine(xp, t, self.before.target(xp, t), self.after.target(xp, t))

    def combine(self, xp: Any, t: Any, before: Any, after: Any) -> Any:
        """The target from the positions of ``before`` and ``after`` at t."""
        if self.shaping == "step":
            return xp.where(t < self.time, before, after)
        u = (t - self.time) / self.duration
        s = xp.where(u < 0.0, 0.0, xp.where(u < 1.0, u**3 * (10.0 - 15.0 * u + 6.0 * u**2), 1.0))
        return (1.0 - s) * before + s * after

    def jump_times(self) -> tuple[float, ...]:
        """The switch time (r jumps), or for minimum jerk its start and end (r''' jumps there:
        s''' = 60 at both ends), with those of ``before`` and ``after``."""
        t = float(self.time)
        own = (t,) if self.shaping == "step" else (t, t + float(self.duration))
        return tuple(sorted({*self.before.jump_times(), *self.after.jump_times(), *own}))
