"""Timing and accuracy of the closed-loop baselines, as plain dicts a benchmark script can tabulate.

Every figure is measured when the function is called: wall-clock time (``time.perf_counter``,
integration only, after any compilation) and the state error against a reference trajectory of
:func:`trirotor.simulation.simulate` with ``solver="dopri8"`` at tight tolerances (rtol = atol =
1e-12 unless told otherwise), computed once per process and cached.

Errors (:func:`state_errors`) are maxima over the saved times: position (m), velocity (m/s),
attitude (rad, the angle of the relative rotation, so the quaternion's norm and sign do not
count), body rate (rad/s), rotor speed (rad/s), and ``error``, their maximum after dividing each
by its scale: 1 m, 1 m/s, 1 rad, 1 rad/s and the largest reference rotor speed. The reference is
not exact: its interior save points are dense-output interpolants, and against rtol = 1e-14 the
rtol 1e-12 runs are off by up to 1.7e-9 (``h2-spiral``, 100 s) and 4.6e-10
(``relaxed-hover-move``) in this measure, so baseline errors below about 1e-9 are not resolved
(``benchmarks/baselines.py --check-reference`` measures it again).

Benchmark cases:

- closed loop, ``h2-spiral`` (output zeroing on ``stable``) and ``relaxed-hover-move`` (relaxed
  hover LQR on ``paper``), 100 s: :func:`measure_numpy_rk4`, :func:`measure_solve_ivp` (at the
  accuracy of a given error, e.g. the RK4 loop's) and :func:`measure_reference_rk4` (the project's
  JAX simulator at the same fixed step, for context);
- open loop from the ``paper`` preset's spinning hover, perturbed, 1 s:
  :func:`benchmarks.open_loop.measure_mujoco` (MuJoCo RK4 with the thrust and drag held over each
  step, and the numpy RK4 loop on the same problem), with the same error measure.
"""

from __future__ import annotations

import functools
import time
from typing import Any

import numpy as np

from benchmarks.numpy_baseline import closed_loop
from benchmarks.numpy_model import integrate_solve_ivp, rk4
from trirotor.model.dynamics import QuaternionModel
from trirotor.scenarios import load_scenario
from trirotor.simulation import simulate
from trirotor.simulation.steps import closed_loop_jumps, fixed_step_grid

__all__ = [
    "CLOSED_LOOP_SCENARIOS",
    "REFERENCE_TOLERANCE",
    "measure_numpy_rk4",
    "measure_reference_rk4",
    "measure_solve_ivp",
    "reference_trajectory",
    "rk4_steps",
    "save_times",
    "scenario",
    "state_errors",
    "steps_per_save",
]

CLOSED_LOOP_SCENARIOS = ("h2-spiral", "relaxed-hover-move")
REFERENCE_TOLERANCE = 1e-12


@functools.cache
def scenario(name: str) -> tuple[QuaternionModel, Any, np.ndarray]:
    """(plant, JAX controller, x0) of a shipped scenario, built once per process."""
    return load_scenario(name).build()


def save_times(duration: float, n_save: int) -> np.ndarray:
    """``n_save`` equally spaced save times over (0, duration)."""
    return np.linspace(0.0, duration, n_save)


@functools.cache
def reference_trajectory(
    name: str,
    duration: float = 100.0,
    n_save: int = 1001,
    rtol: float = REFERENCE_TOLERANCE,
    atol: float = REFERENCE_TOLERANCE,
) -> tuple[np.ndarray, np.ndarray]:
    """(ts, xs) of a scenario by the reference simulator (dopri8), equally spaced save times."""
    plant, controller, x0 = scenario(name)
    ts = save_times(duration, n_save)
    traj = simulate(
        plant, controller, x0, (0.0, duration), saveat=ts, solver="dopri8", rtol=rtol, atol=atol
    )
    if traj.status != "completed":
        raise RuntimeError(f"reference run of {name!r} stopped: {traj.message}")
    return traj.t[:n_save], traj.x[:n_save]


def _attitude_angle(e: np.ndarray, e_ref: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation between e and e_ref: 2 atan2(|v|, |w|) of conj(e_ref) e."""
    w0, v0 = e_ref[..., 0], e_ref[..., 1:]
    w1, v1 = e[..., 0], e[..., 1:]
    w = w0 * w1 + np.sum(v0 * v1, axis=-1)
    v = w0[..., None] * v1 - w1[..., None] * v0 - np.cross(v0, v1)
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=-1), np.abs(w))


def state_errors(x: np.ndarray, x_ref: np.ndarray) -> dict[str, float]:
    """Maximum errors over time of states (T, 13 + n) against a reference (module doc)."""
    x, x_ref = np.asarray(x), np.asarray(x_ref)
    if x.shape != x_ref.shape:
        raise ValueError(f"x: shape {x.shape} differs from the reference's {x_ref.shape}")

    def worst(a: np.ndarray) -> float:
        return float(np.max(np.linalg.norm(a, axis=-1)))

    rotor_scale = float(np.max(np.abs(x_ref[:, 13:])))
    errors = {
        "position": worst(x[:, 0:3] - x_ref[:, 0:3]),
        "velocity": worst(x[:, 3:6] - x_ref[:, 3:6]),
        "attitude": float(np.max(_attitude_angle(x[:, 6:10], x_ref[:, 6:10]))),
        "body_rate": worst(x[:, 10:13] - x_ref[:, 10:13]),
        "rotor_speed": float(np.max(np.abs(x[:, 13:] - x_ref[:, 13:]))),
    }
    errors["error"] = max(
        errors["position"],
        errors["velocity"],
        errors["attitude"],
        errors["body_rate"],
        errors["rotor_speed"] / rotor_scale,
    )
    return errors


def rk4_steps(name: str, duration: float, dt: float) -> int:
    """Steps of a fixed-step run of a scenario over (0, duration): the grid with the one-ulp
    steps onto the reference switch (:mod:`trirotor.simulation.steps`)."""
    _, controller, _ = scenario(name)
    jumps = closed_loop_jumps([controller], 0.0, duration)
    return len(fixed_step_grid(0.0, duration, dt, jumps)) - 1


def steps_per_save(duration: float, n_save: int, dt: float) -> int:
    """Fixed steps of dt between two of the ``n_save`` save times (an integer, or ValueError)."""
    every = (duration / (n_save - 1)) / dt
    if abs(every - round(every)) > 1e-9 * every:
        raise ValueError(
            f"dt: the save spacing {duration / (n_save - 1)} s must be a multiple of dt = {dt}"
        )
    return round(every)


# --------------------------------------------------------------------------- closed loop


def measure_numpy_rk4(
    name: str = "h2-spiral",
    *,
    duration: float = 100.0,
    dt: float = 1e-3,
    n_save: int = 1001,
) -> dict[str, Any]:
    """The numpy closed loop of a scenario by the plain Python RK4 loop at fixed step dt.

    The loop takes the reference simulator's steps exactly, the reference's switch approached
    from the left (:func:`~benchmarks.numpy_model.rk4`), so its results equal
    ``simulate(..., solver="rk4")`` to rounding.
    """
    plant, controller, x0 = scenario(name)
    loop = closed_loop(plant, controller)
    _, x_ref = reference_trajectory(name, duration, n_save)
    every = steps_per_save(duration, n_save, dt)
    start = time.perf_counter()
    _, xs = rk4(
        loop,
        x0,
        (0.0, duration),
        dt,
        save_every=every,
        breakpoints=loop.breakpoints,
    )
    wall = time.perf_counter() - start
    steps = rk4_steps(name, duration, dt)
    return {
        "baseline": "numpy-rk4",
        "scenario": name,
        "duration": duration,
        "dt": dt,
        "steps": steps,
        "rhs_evaluations": 4 * steps,
        "wall_time": wall,
        "time_per_step": wall / steps,
        "errors": state_errors(xs, x_ref),
    }


def measure_solve_ivp(
    name: str = "h2-spiral",
    *,
    duration: float = 100.0,
    method: str = "DOP853",
    target_error: float | None = None,
    rtols: tuple[float, ...] = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13),
    atol_factor: float = 1.0,
    n_save: int = 1001,
) -> dict[str, Any]:
    """The numpy closed loop by :func:`scipy.integrate.solve_ivp`, loosest tolerance first.

    Each rtol of ``rtols`` is tried in order (atol = atol_factor * rtol) until the run's
    ``error`` is at most ``target_error`` (the stated accuracy, e.g. the RK4 loop's error); that
    run is the ``chosen`` one. Without a target every rtol is run and the last is chosen.
    ``chosen`` is None if no tolerance reached the target.
    """
    plant, controller, x0 = scenario(name)
    loop = closed_loop(plant, controller)
    t_ref, x_ref = reference_trajectory(name, duration, n_save)
    tries = []
    chosen = None
    for rtol in rtols:
        sol = integrate_solve_ivp(
            loop,
            x0,
            (0.0, duration),
            t_eval=t_ref,
            method=method,
            rtol=rtol,
            atol=atol_factor * rtol,
            breakpoints=loop.breakpoints,
        )
        entry: dict[str, Any] = {
            "rtol": rtol,
            "atol": atol_factor * rtol,
            "success": sol.success,
            "message": sol.message,
            "nfev": sol.nfev,
            "wall_time": sol.wall_time,
            "time_per_evaluation": sol.wall_time / max(sol.nfev, 1),
        }
        if sol.success and len(sol.t) == len(t_ref):
            entry["errors"] = state_errors(sol.x, x_ref)
        tries.append(entry)
        if (
            target_error is not None
            and "errors" in entry
            and entry["errors"]["error"] <= target_error
        ):
            chosen = entry
            break
    if target_error is None:
        chosen = tries[-1]
    return {
        "baseline": f"solve_ivp-{method}",
        "scenario": name,
        "duration": duration,
        "target_error": target_error,
        "breakpoints": list(loop.breakpoints),
        "chosen": chosen,
        "tries": tries,
    }


def measure_reference_rk4(
    name: str = "h2-spiral",
    *,
    duration: float = 100.0,
    dt: float = 1e-3,
    n_save: int = 1001,
) -> dict[str, Any]:
    """The project's JAX simulator (``solver="rk4"``, step dt), timed after compilation."""
    plant, controller, x0 = scenario(name)
    _, x_ref = reference_trajectory(name, duration, n_save)
    ts = save_times(duration, n_save)

    def run() -> Any:
        return simulate(plant, controller, x0, (0.0, duration), saveat=ts, solver="rk4", dt=dt)

    start = time.perf_counter()
    run()
    first = time.perf_counter() - start
    start = time.perf_counter()
    traj = run()
    wall = time.perf_counter() - start
    steps = rk4_steps(name, duration, dt)
    return {
        "baseline": "reference-rk4 (JAX, diffrax)",
        "scenario": name,
        "duration": duration,
        "dt": dt,
        "steps": steps,
        "compile_and_first_run": first,
        "wall_time": wall,
        "time_per_step": wall / steps,
        "errors": state_errors(traj.x[:n_save], x_ref),
    }
