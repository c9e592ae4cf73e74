"""What both simulators share: options, events, statuses, messages, and a raw run -> Trajectory.

The plant is always integrated in quaternion form (16 states for the trirotor), so the Euler-angle
singularity cos(theta) = 0 never stops a run; Euler angles are derived for plots. A run stops
cleanly, and says why, when

- ``alpha_singular``: a rotor speed falls below ``rotor_margin`` times the initial largest rotor
  speed, or the controller's decoupling matrix loses rank (sigma_min / sigma_max < ``alpha_rcond``):
  the output-zeroing law is undefined there;
- ``non_finite``: the state is not finite;
- ``divergence``: |xi| > ``max_position``, |omega_r| > ``max_body_rate`` or a rotor speed exceeds
  ``max_rotor_factor`` times the initial largest one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import jax
import jax.numpy as jnp
import numpy as np

from trirotor.model.dynamics import EulerModel, QuaternionModel, quaternion_state_from_euler_state
from trirotor.trajectory import Trajectory

__all__ = [
    "BACKENDS",
    "EVENTS",
    "SOLVERS",
    "STATUSES",
    "Runs",
    "SimulationOptions",
    "message",
    "prepare",
    "trajectory",
]

EVENTS = ("alpha_singular", "non_finite", "divergence")
"""The events that stop a run, in the order they are reported when several fire."""
STATUSES = ("completed", *EVENTS, "max_steps")
"""Trajectory.status, by the numba kernels' status code."""
BACKENDS = ("jax", "numba")
SOLVERS = ("tsit5", "dopri5", "dopri8", "rk4")


@dataclass(frozen=True)
class SimulationOptions:
    """Solver and event settings of :func:`~trirotor.simulation.simulate` (all keyword
    arguments there)."""

    solver: Literal["tsit5", "dopri5", "dopri8", "rk4"] = "tsit5"
    rtol: float = 1e-8
    atol: float = 1e-10
    dt: float | None = None
    max_steps: int = 1_000_000
    rotor_margin: float = 0.01
    alpha_rcond: float = 1e-6
    max_position: float = 1e4
    max_body_rate: float = 1e3
    max_rotor_factor: float = 20.0
    progress: bool = False

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ValueError(f"solver: must be one of {sorted(SOLVERS)}, got {self.solver!r}")
        if self.solver == "rk4" and self.dt is None:
            raise ValueError("dt: the fixed-step 'rk4' solver needs a step dt > 0 (s)")
        if self.dt is not None and not self.dt > 0:
            raise ValueError(f"dt: must be > 0 s, got {self.dt!r}")
        for name in ("rtol", "atol", "rotor_margin", "max_position", "max_body_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class Runs:
    """Validated runs for a backend: run i simulates ``plants[i]`` under ``controllers[i]`` from
    ``x0s[i]`` (quaternion form) over (t0, t1), saving at ``ts``; ``floors`` and ``ceilings``
    are its rotor-speed event limits, ``jumps`` the closed loops' jump times in (t0, t1]."""

    plants: list[QuaternionModel]
    controllers: list[Any]
    x0s: np.ndarray
    t0: float
    t1: float
    ts: np.ndarray
    options: SimulationOptions
    floors: list[float]
    ceilings: list[float]
    jumps: np.ndarray
    record: dict[str, Any]


def prepare(
    model: QuaternionModel | EulerModel,
    x0: Any,
    t_span: tuple[float, float],
    saveat: int | Sequence[float],
    options: dict[str, Any],
) -> tuple[SimulationOptions, QuaternionModel, np.ndarray, float, float, np.ndarray]:
    """Validated (options, plant, x0 in quaternion form, t0, t1, ts)."""
    opts = SimulationOptions(**options)
    x0 = np.asarray(x0, dtype=float)
    if isinstance(model, EulerModel):
        plant = model.quaternion()
        x0 = np.asarray(jax.vmap(quaternion_state_from_euler_state)(jnp.atleast_2d(x0))).reshape(
            (*x0.shape[:-1], x0.shape[-1] + 1)
        )
    else:
        plant = model
    if x0.shape[-1] != plant.n_states or x0.ndim not in (1, 2):
        raise ValueError(
            f"x0: expected shape ({plant.n_states},) or (N, {plant.n_states}), got {x0.shape}"
        )
    if not np.all(np.isfinite(x0)):
        raise ValueError("x0: must be finite")
    t0, t1 = (float(t) for t in t_span)
    if not t1 > t0:
        raise ValueError(f"t_span: need t1 > t0, got {t_span}")
    ts = np.linspace(t0, t1, saveat) if np.isscalar(saveat) else np.asarray(saveat, dtype=float)
    if ts.ndim != 1 or ts[0] < t0 or ts[-1] > t1 or np.any(np.diff(ts) <= 0):
        raise ValueError("saveat: times must be increasing and inside t_span")
    return opts, plant, x0, t0, t1, ts


def rotor_limits(x0: np.ndarray, opts: SimulationOptions) -> tuple[float, float]:
    """(floor, ceiling) of the rotor-speed events, relative to the largest initial speed of x0
    (one state or a batch)."""
    speeds = float(np.abs(np.atleast_2d(x0)[:, 13:]).max())
    return opts.rotor_margin * speeds, opts.max_rotor_factor * max(speeds, 1.0)


def record(opts: SimulationOptions, plant, t0, t1, jumps, settings) -> dict[str, Any]:
    """The settings a Trajectory records."""
    return {
        "solver": opts.solver, "rtol": opts.rtol, "atol": opts.atol, "dt": opts.dt,
        "t_span": [t0, t1], "jump_times": jumps.tolist(), "reaction": plant.reaction,
        "rotor_drag": plant.rotor_drag, "airframe": plant.airframe.name, **(settings or {}),
    }  # fmt: skip


def message(status: str, t_end: float, x_end: np.ndarray, floor: float) -> str:
    """The Trajectory.message of a run that ended with ``status``."""
    if status == "alpha_singular":
        Omega = np.abs(x_end[13:])
        i = int(np.argmin(Omega))
        if Omega[i] < floor:
            return (
                f"rotor {i + 1} speed fell to {Omega[i]:.3g} rad/s at t = {t_end:.4f} s: "
                "the decoupling matrix alpha is singular there"
            )
        return f"the decoupling matrix alpha lost rank at t = {t_end:.4f} s"
    if status == "non_finite":
        return f"the state became non-finite after t = {t_end:.4f} s"
    if status == "divergence":
        return f"the state diverged (position, body rate or rotor speed limit) at t = {t_end:.4f} s"
    if status == "max_steps":
        return f"the solver reached its step limit at t = {t_end:.4f} s"
    return f"completed at t = {t_end:.4f} s"


def trajectory(
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    r: np.ndarray,
    status: str,
    floor: float,
    settings: dict[str, Any],
) -> Trajectory:
    """A raw run (its finite samples) as a Trajectory, with the message of its status."""
    if len(t) == 0:
        raise ValueError("run: no finite state was saved")
    return Trajectory(
        t=t, x=x, u=u, output=y, reference=r, status=status,
        message=message(status, float(t[-1]), x[-1], floor), settings=settings,
    )  # fmt: skip
