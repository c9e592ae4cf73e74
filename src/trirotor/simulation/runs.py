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

import dataclasses
import math
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import jax
import jax.numpy as jnp
import numpy as np

from trirotor.errors import InputError, check_number
from trirotor.model.dynamics import (
    EulerModel,
    QuaternionModel,
    check_euler_state,
    quaternion_state_from_euler_state,
)
from trirotor.model.faults import Fault, FaultedPlant
from trirotor.trajectory import Trajectory

__all__ = [
    "BACKENDS",
    "EVENTS",
    "SOLVERS",
    "STATUSES",
    "LongRunWarning",
    "Runs",
    "SimulationOptions",
    "final_status",
    "kept_samples",
    "message",
    "prepare",
    "trajectory",
]

_quaternion_states = jax.jit(jax.vmap(quaternion_state_from_euler_state))
"""Quaternion form of each Euler state: one compiled call per shape, not op-by-op dispatch."""

EVENTS = ("alpha_singular", "non_finite", "divergence")
"""The events that stop a run, in the order they are reported when several fire."""
STATUSES = ("completed", *EVENTS, "max_steps")
"""Trajectory.status, by the numba kernels' status code."""
BACKENDS = ("jax", "numba")
LONG_RUN_SECONDS = 1e4
"""Adaptive runs longer than this (simulated seconds) warn before they start."""
LONG_RUN_STEPS = 1e7
"""Fixed-step runs of more steps than this warn before they start."""


class LongRunWarning(UserWarning):
    """A run that will take long: the message estimates its cost."""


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
            raise InputError(f"solver: must be one of {sorted(SOLVERS)}, got {self.solver!r}")
        if self.solver == "rk4" and self.dt is None:
            raise InputError("dt: the fixed-step 'rk4' solver needs a step dt > 0 (s)")
        if self.dt is not None:
            check_number(self.dt, "dt (s)", low=0.0, low_open=True)
        for name, (low, high, low_open, high_open) in _RANGES.items():
            check_number(
                getattr(self, name), name, low=low, high=high, low_open=low_open,
                high_open=high_open, integer=name == "max_steps",
            )  # fmt: skip
        if not isinstance(self.progress, bool):
            raise InputError(f"progress: must be true or false, got {self.progress!r}")


_RANGES = {
    "rtol": (0.0, 0.1, True, False),
    "atol": (0.0, 1.0, True, False),
    "max_steps": (1, 1e9, False, False),
    "rotor_margin": (0.0, 1.0, True, True),
    "alpha_rcond": (0.0, 1.0, False, True),
    "max_position": (0.0, math.inf, True, True),
    "max_body_rate": (0.0, math.inf, True, True),
    "max_rotor_factor": (1.0, math.inf, True, True),
}
"""Valid ranges of the numeric options: (low, high, low end open, high end open)."""


@dataclass(frozen=True)
class Runs:
    """Validated runs for a backend: run i simulates ``plants[i]`` (the quaternion-form vehicle
    through its faults) under ``controllers[i]`` from ``x0s[i]`` (quaternion form) over (t0, t1),
    saving at ``ts``; ``floors`` and ``ceilings`` are its rotor-speed event limits, ``records``
    its Trajectory's settings; ``jumps`` are the closed loops' and the faults' jump times in
    (t0, t1]."""

    plants: list[FaultedPlant]
    controllers: list[Any]
    x0s: np.ndarray
    t0: float
    t1: float
    ts: np.ndarray
    options: SimulationOptions
    floors: list[float]
    ceilings: list[float]
    jumps: np.ndarray
    records: list[dict[str, Any]]


def prepare(
    model: QuaternionModel | EulerModel,
    x0: Any,
    t_span: tuple[float, float],
    saveat: int | Sequence[float],
    options: dict[str, Any],
) -> tuple[SimulationOptions, QuaternionModel, np.ndarray, float, float, np.ndarray]:
    """Validated (options, plant, x0 in quaternion form, t0, t1, ts)."""
    opts = options_of(options)
    x0 = _array(x0, "x0")
    if isinstance(model, EulerModel):
        _check_shape(x0, model.n_states)
        check_euler_state(x0, "x0")
        plant = model.quaternion()
        x0 = np.asarray(_quaternion_states(jnp.atleast_2d(x0))).reshape(
            (*x0.shape[:-1], x0.shape[-1] + 1)
        )
    else:
        plant = model
    _check_shape(x0, plant.n_states)
    if not np.all(np.isfinite(x0)):
        raise InputError("x0: must be finite")
    norms = np.linalg.norm(np.atleast_2d(x0)[:, 6:10], axis=1)
    if np.any(norms < 1e-6):
        raise InputError(
            f"x0: the quaternion x0[6:10] must have norm > 1e-6 (about 1), got {norms.min():.3g}"
        )
    if len(t_span) != 2:
        raise InputError(f"t_span: expected (t0, t1), got {t_span!r}")
    t0 = check_number(t_span[0], "t_span[0] (s)")
    t1 = check_number(t_span[1], "t_span[1] (s)")
    if not t1 > t0:
        raise InputError(f"t_span: need t1 > t0, got {tuple(t_span)}")
    ts = _save_times(saveat, t0, t1)
    _check_cost(opts, t0, t1)
    return opts, plant, x0, t0, t1, ts


def options_of(options: dict[str, Any]) -> SimulationOptions:
    """Validated options; an unknown name is an :class:`InputError` listing the valid ones."""
    valid = [f.name for f in dataclasses.fields(SimulationOptions)]
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise InputError(f"options: unknown {unknown}; valid options are {valid}")
    return SimulationOptions(**options)


def _array(value: Any, field: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{field}: expected an array of numbers, got {value!r}") from None


def _check_shape(x0: np.ndarray, n: int) -> None:
    if x0.ndim not in (1, 2) or x0.shape[-1] != n:
        raise InputError(f"x0: expected shape ({n},) or (N, {n}), got {x0.shape}")


def _save_times(saveat: Any, t0: float, t1: float) -> np.ndarray:
    if np.isscalar(saveat):
        n = check_number(saveat, "saveat (number of save times)", low=2, high=1e7, integer=True)
        return np.linspace(t0, t1, n)
    ts = _array(saveat, "saveat")
    if ts.ndim != 1 or len(ts) == 0 or not np.all(np.isfinite(ts)):
        raise InputError("saveat: expected a non-empty 1-D array of finite times")
    if ts[0] < t0 or ts[-1] > t1 or np.any(np.diff(ts) <= 0):
        raise InputError(
            f"saveat: times must be strictly increasing and inside t_span = [{t0:g}, {t1:g}] s"
        )
    return ts


def _user_stacklevel() -> int:
    """The ``stacklevel`` of a warning raised here that names the first caller outside the
    package (simulate, simulate_ensemble and a sweep's chunk reach this at different depths)."""
    package = str(Path(__file__).parents[1])
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_code.co_filename.startswith(package):
        frame, level = frame.f_back, level + 1
    return level


def _check_cost(opts: SimulationOptions, t0: float, t1: float) -> None:
    """Refuse a fixed-step run longer than its step limit; warn before a long one starts."""
    if opts.dt is not None:
        steps = (t1 - t0) / opts.dt
        if steps > opts.max_steps:
            raise InputError(
                f"dt: {opts.dt:g} s over {t1 - t0:g} s takes {steps:.3g} steps, more than "
                f"max_steps = {opts.max_steps}; raise max_steps or dt, or shorten the run"
            )
        if steps > LONG_RUN_STEPS:
            warnings.warn(
                f"long run: {steps:.3g} fixed steps of {opts.dt:g} s over {t1 - t0:g} s "
                f"(about {steps * 2e-6:.3g} s on the numba backend, "
                f"{steps * 2e-5:.3g} s on jax)",
                LongRunWarning,
                stacklevel=_user_stacklevel(),
            )
    elif t1 - t0 > LONG_RUN_SECONDS:
        warnings.warn(
            f"long run: {t1 - t0:.3g} s of simulated time with adaptive steps; at the typical "
            f"1e-3 to 1e-2 s per step that is 1e5 to 1e6 steps per 1000 s (max_steps = "
            f"{opts.max_steps}; the run ends with status max_steps if it needs more)",
            LongRunWarning,
            stacklevel=_user_stacklevel(),
        )


def rotor_limits(x0: np.ndarray, opts: SimulationOptions) -> tuple[np.ndarray, np.ndarray]:
    """(floors, ceilings) of the rotor-speed events of each state of x0 (one state or a batch),
    relative to that state's largest initial rotor speed."""
    speeds = np.abs(np.atleast_2d(x0)[:, 13:]).max(axis=1)
    return opts.rotor_margin * speeds, opts.max_rotor_factor * np.maximum(speeds, 1.0)


def record(
    opts: SimulationOptions, plant, t0, t1, jumps, settings, faults: Sequence[Fault] = ()
) -> dict[str, Any]:
    """The settings a Trajectory records (its plant faults, if any, as ``faults``)."""
    faulted = {"faults": [{"fault": type(f).__name__, **vars(f)} for f in faults]}
    return {
        "solver": opts.solver, "rtol": opts.rtol, "atol": opts.atol, "dt": opts.dt,
        "t_span": [t0, t1], "jump_times": jumps.tolist(), "reaction": plant.reaction,
        "rotor_drag": plant.rotor_drag, "airframe": plant.airframe.name,
        **(faulted if faults else {}), **(settings or {}),
    }  # fmt: skip


def message(
    status: str, t_end: float, x_end: np.ndarray, floor: float, cause: str | None = None
) -> str:
    """The Trajectory.message of a run that ended with ``status`` (``cause``: the first
    non-finite quantity, :func:`non_finite_cause`)."""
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
        if cause is not None:
            return f"non-finite {cause} just after t = {t_end:.4f} s; the run stopped there"
        return f"the state became non-finite in the step after t = {t_end:.4f} s"
    if status == "divergence":
        return f"the state diverged (position, body rate or rotor speed limit) at t = {t_end:.4f} s"
    if status == "max_steps":
        return f"the solver reached its step limit at t = {t_end:.4f} s"
    return f"completed at t = {t_end:.4f} s"


def non_finite_cause(plant: FaultedPlant, controller: Any, t: float, x: np.ndarray) -> str | None:
    """The first non-finite quantity of the closed loop at x, at t or just after it (a law or
    the plant may jump there): a motor torque, else a state derivative; None when all are
    finite."""
    for s in (t, float(np.nextafter(t, math.inf))):
        ts, xs = jnp.asarray(s), jnp.asarray(x)
        model = plant.model
        u = np.zeros(model.n_inputs) if controller is None else np.asarray(controller(ts, xs))
        if not np.all(np.isfinite(u)):
            i = int(np.argmin(np.isfinite(u)))
            return f"motor torque {model.input_names[i]} = {u[i]}"
        dx = np.asarray(plant.F(ts, xs, jnp.asarray(u)))
        if not np.all(np.isfinite(dx)):
            i = int(np.argmin(np.isfinite(dx)))
            return f"d/dt {model.state_names[i]} = {dx[i]}"
    return None


def kept_samples(t: np.ndarray, count: np.ndarray) -> np.ndarray:
    """Which raw samples a run keeps, for runs of ``count[i]`` samples in the rows of ``t``
    (N, S): both backends save the requested times and, to keep the state at an event, the end
    time (diffrax SaveAt(ts, t1=True)); a run that reaches t1 = ts[-1] saves t1 twice. The last
    of equal times is kept."""
    index = np.arange(t.shape[1])
    last = index == (count[:, None] - 1)
    later = np.concatenate([t[:, 1:] > t[:, :-1], np.zeros((len(t), 1), dtype=bool)], axis=1)
    return (index < count[:, None]) & (later | last)


def final_status(
    status: str, plant: FaultedPlant, controller: Any, t_end: float, x_end: np.ndarray
) -> tuple[str, str | None]:
    """A raw run's status and, if it stopped non-finite, the cause (:func:`non_finite_cause`):
    a run that hit its step limit because the closed loop is not finite where it stopped (an
    adaptive solver rejects such steps until the limit) is ``non_finite``; a ``non_finite`` run
    stays so."""
    if status not in ("non_finite", "max_steps"):
        return status, None
    cause = non_finite_cause(plant, controller, t_end, x_end)
    return ("non_finite" if cause is not None else status), cause


def trajectory(
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    r: np.ndarray,
    status: str,
    floor: float,
    settings: dict[str, Any],
    plant: FaultedPlant,
    controller: Any,
) -> Trajectory:
    """A raw run (its finite samples) as a Trajectory (:func:`kept_samples`), with its
    :func:`final_status` and the message of it; the message of a non-finite run names the
    first non-finite quantity."""
    if len(t) == 0:
        raise ValueError("run: no finite state was saved")
    keep = kept_samples(t[None], np.array([len(t)]))[0]
    t, x, u, y, r = t[keep], x[keep], u[keep], y[keep], r[keep]
    status, cause = final_status(status, plant, controller, float(t[-1]), x[-1])
    return Trajectory(
        t=t, x=x, u=u, output=y, reference=r, status=status,
        message=message(status, float(t[-1]), x[-1], floor, cause), settings=settings,
    )  # fmt: skip
