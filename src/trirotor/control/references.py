"""Position references for output zeroing (paper Eq. 43-45, Sec. 4.3).

A reference is a frozen pytree with ``__call__(t) -> (3,)``; the output-zeroing law takes its time
derivatives (up to the relative degree, 3) by autodiff, exactly.
"""

from __future__ import annotations

import abc
from typing import Literal

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

__all__ = ["Circle", "Reference", "SetPoint", "Spiral", "Switched", "spiral_radius"]


class Reference(eqx.Module):
    """A position target r(t) (m) in the inertial frame."""

    @abc.abstractmethod
    def __call__(self, t: Array) -> Float[Array, 3]:
        """The target position at time t (s)."""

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

    def __call__(self, t: Array) -> Array:
        return self.position + 0.0 * t


def spiral_radius(t: Array, radius: Array, rho: Array, delta: Array) -> Array:
    """A(t) = -k (2/pi) atan(rho (t - delta)) + k with k = r_o / 2 (paper Eq. 45)."""
    k = radius / 2.0
    return -k * (2.0 / jnp.pi) * jnp.arctan(rho * (t - delta)) + k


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

    def __call__(self, t: Array) -> Array:
        A = spiral_radius(t, self.radius, self.rho, self.delta)
        w = 2.0 * jnp.pi * self.frequency * t
        return self.center + jnp.stack([A * jnp.cos(w), -A * jnp.sin(w), 0.0 * t])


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

    def __call__(self, t: Array) -> Array:
        w = 2.0 * jnp.pi * self.frequency * t
        return self.center + self.radius * jnp.stack([jnp.cos(w), -jnp.sin(w), 0.0 * t])


class Switched(Reference):
    """``before`` until ``time``, then ``after`` (the paper switches [0,0,0] -> [20,25,30] at 50 s).

    ``shaping="step"`` switches at once, as the paper does (a step in a relative-degree-3 output);
    ``"minimum_jerk"`` blends with s = 10 u^3 - 15 u^4 + 6 u^5, u = (t - time) / duration.
    """

    before: Reference
    after: Reference
    time: Float[Array, ""]
    duration: Float[Array, ""]
    shaping: Literal["step", "minimum_jerk"] = eqx.field(static=True)

    def __init__(self, before, after, time, *, shaping="step", duration=10.0):
        if shaping not in ("step", "minimum_jerk"):
            raise ValueError(f"shaping: must be 'step' or 'minimum_jerk', got {shaping!r}")
        if not float(duration) > 0:
            raise ValueError(f"duration: must be > 0 s, got {duration!r}")
        self.before, self.after = before, after
        self.time = jnp.asarray(time, dtype=float)
        self.duration = jnp.asarray(duration, dtype=float)
        self.shaping = shaping

    def __call__(self, t: Array) -> Array:
        if self.shaping == "step":
            return jnp.where(t < self.time, self.before(t), self.after(t))
        u = jnp.clip((t - self.time) / self.duration, 0.0, 1.0)
        s = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
        return (1.0 - s) * self.before(t) + s * self.after(t)

    def jump_times(self) -> tuple[float, ...]:
        """The switch time (r jumps), or for minimum jerk its start and end (r''' jumps there:
        s''' = 60 at both ends), with those of ``before`` and ``after``."""
        t = float(self.time)
        own = (t,) if self.shaping == "step" else (t, t + float(self.duration))
        return tuple(sorted({*self.before.jump_times(), *self.after.jump_times(), *own}))
