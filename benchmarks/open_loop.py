"""The open-loop case: the spinning hover flown without feedback, and MuJoCo on it.

The ``paper`` preset's spinning hover, perturbed (:func:`open_loop_case`), 1 s at the hover
torques: :func:`measure_mujoco` times MuJoCo RK4 (:mod:`benchmarks.mujoco_baseline`) and the
numpy RK4 loop on it, with errors against :func:`open_loop_reference`, the reference simulator
(dopri8 at rtol = atol = 1e-12), in the measure of :func:`benchmarks.measure.state_errors`.
The suite (:mod:`benchmarks.suite`) runs the same case at zero torque against the fast path.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.measure import REFERENCE_TOLERANCE, save_times, state_errors, steps_per_save
from benchmarks.numpy_model import NumpyVehicle, rk4
from trirotor.analysis.equilibria import find_relative_equilibrium
from trirotor.model.airframe import preset
from trirotor.model.dynamics import QuaternionModel
from trirotor.model.rotation import quaternion_from_euler
from trirotor.simulation import simulate
from trirotor.simulation.steps import fixed_step_count

__all__ = ["ConstantTorque", "measure_mujoco", "open_loop_case", "open_loop_reference"]


class ConstantTorque(eqx.Module):
    """controller(t, x) = u, constant motor torques for the reference simulator."""

    u: jax.Array

    def __call__(self, t: jax.Array, x: jax.Array) -> jax.Array:
        return self.u


@functools.cache
def _hover(airframe: str):
    return find_relative_equilibrium(QuaternionModel(preset(airframe)))


def open_loop_case(
    airframe: str = "paper", *, perturbed: bool = True
) -> tuple[QuaternionModel, np.ndarray, np.ndarray]:
    """(plant, x0, torques): the spinning hover's torques from the hover, optionally perturbed
    (0.3 m/s, 3 deg of tilt, 1-2 rad/s of body rate, 1-2 % of rotor speed)."""
    eq = _hover(airframe)
    x0 = np.array(eq.quaternion_state)
    if perturbed:
        x0[3:6] += [0.3, -0.2, 0.1]
        tilt = np.asarray(quaternion_from_euler(jnp.radians(jnp.array([3.0, -2.0, 1.0]))))
        w0, v0 = x0[6], x0[7:10]
        w1, v1 = tilt[0], tilt[1:]
        x0[6] = w0 * w1 - v0 @ v1
        x0[7:10] = w0 * v1 + w1 * v0 + np.cross(v0, v1)
        x0[10:13] += [1.0, -2.0, 0.5]
        x0[13:] *= [1.02, 0.98, 1.01]
    return QuaternionModel(preset(airframe)), x0, np.array(eq.torques)


@functools.cache
def open_loop_reference(
    airframe: str = "paper",
    perturbed: bool = True,
    duration: float = 1.0,
    n_save: int = 11,
    rtol: float = REFERENCE_TOLERANCE,
    zero_torque: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """(ts, xs) of :func:`open_loop_case` by the reference simulator (dopri8, rtol = atol),
    under the hover torques or, with ``zero_torque``, none (the suite's fast-path case)."""
    plant, x0, torques = open_loop_case(airframe, perturbed=perturbed)
    ts = save_times(duration, n_save)
    traj = simulate(
        plant,
        None if zero_torque else ConstantTorque(jnp.asarray(torques)),
        x0,
        (0.0, duration),
        saveat=ts,
        solver="dopri8",
        rtol=rtol,
        atol=rtol,
    )
    return traj.t[:n_save], traj.x[:n_save]


def measure_mujoco(
    airframe: str = "paper",
    *,
    duration: float = 1.0,
    dt: float = 1e-3,
    forces: str = "step",
    perturbed: bool = True,
    n_save: int = 11,
    repeat: int = 3,
) -> dict[str, Any]:
    """MuJoCo RK4, open loop at the hover torques from the (perturbed) spinning hover.

    Reports the time per step of the Python loop (forces computed in numpy, mj_step), of bare
    mj_step calls, the errors at dt and at dt / 2 (their ratio shows the order: 2 for the
    force hold of ``forces="step"``), and the numpy RK4 loop on the same open-loop problem.
    The best of ``repeat`` timings is reported.
    """
    from benchmarks.mujoco_baseline import MujocoVehicle

    plant, x0, torques = open_loop_case(airframe, perturbed=perturbed)
    _, x_ref = open_loop_reference(airframe, perturbed, duration, n_save)
    results: dict[str, Any] = {
        "baseline": f"mujoco-rk4 (forces={forces})",
        "case": f"{airframe} spinning hover, open loop{', perturbed' if perturbed else ''}",
        "duration": duration,
        "dt": dt,
        "mujoco_version": _mujoco_version(),
    }
    errors = {}
    for h in (dt, dt / 2):
        vehicle = MujocoVehicle(plant.airframe, h, forces=forces)  # type: ignore[arg-type]
        n = round(duration / h)
        every = steps_per_save(duration, n_save, h)
        runs = [vehicle.run(x0, torques, n, save_every=every) for _ in range(repeat)]
        errors[h] = state_errors(runs[0].x, x_ref)
        if h == dt:
            results["steps"] = n
            results["time_per_step"] = min(r.time_per_step for r in runs)
            results["wall_time"] = min(r.wall_time for r in runs)
            results["bare_mj_step_time"] = min(
                vehicle.time_bare_steps(x0, torques, n) for _ in range(repeat)
            )
    results["errors"] = errors[dt]
    results["errors_half_step"] = errors[dt / 2]
    results["error_ratio"] = errors[dt]["error"] / errors[dt / 2]["error"]

    vehicle = NumpyVehicle.from_model(plant)
    every = steps_per_save(duration, n_save, dt)
    best, xs = math.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        _, xs = rk4(lambda t, x: vehicle.F(x, torques), x0, (0.0, duration), dt, save_every=every)
        best = min(best, time.perf_counter() - start)
    steps = fixed_step_count(0.0, duration, dt)
    results["numpy_rk4"] = {
        "time_per_step": best / steps,
        "wall_time": best,
        "errors": state_errors(xs, x_ref),
    }
    return results


def _mujoco_version() -> str:
    import mujoco

    return mujoco.__version__
