"""Where the simulators step: fixed-step grids and the known jumps of a closed loop.

A reference that switches (:class:`~trirotor.control.references.Switched`) makes the closed-loop
vector field jump at known times: output zeroing feeds r''' forward, so its torques jump where r
or one of its first three derivatives does. A Runge-Kutta step across such a time, or one whose
last stage lands on it, is only first-order accurate there. The simulators therefore never
evaluate the law past a jump within a step:

- fixed steps: the grid t_k of diffrax's ``ConstantStepSize`` gains, for each jump t_j, the
  points prevbefore(t_j) and t_j: the step that would end on (or cross) t_j ends one ulp before
  it, a one-ulp step follows, and the next step starts at t_j on the far side of the jump;
- adaptive steps: diffrax's ``ClipStepSizeController(jump_ts=...)``: steps end at
  prevbefore(t_j) and resume at nextafter(t_j), and FSAL methods re-evaluate their first stage.

All three implementations take their steps from here: the JAX reference and the numpy baseline
iterate :func:`fixed_step_grid`, the numba kernels place the same points on the fly.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from trirotor.control.base import as_controller

__all__ = ["closed_loop_jumps", "fixed_step_count", "fixed_step_grid"]


def closed_loop_jumps(
    controllers: Iterable[Any], t0: float, t1: float, extra: Sequence[float] = ()
) -> np.ndarray:
    """Sorted distinct jump times in (t0, t1]: ``extra`` and those of each controller's
    law (:meth:`~trirotor.control.base.Controller.jump_times`)."""
    times = {float(t) for t in extra}
    if not all(math.isfinite(t) for t in times):
        raise ValueError(f"jump_times: must be finite, got {sorted(times)}")
    for controller in {id(c): c for c in controllers}.values():  # each distinct one once
        law = as_controller(controller)
        if law is not None:
            times.update(law.jump_times())
    return np.array(sorted(t for t in times if t0 < t <= t1), dtype=np.float64)


def fixed_step_count(t0: float, t1: float, dt: float) -> int:
    """N = ceil((t1 - t0) / nextafter(dt)): diffrax's ``ConstantStepSize`` steps over (t0, t1)."""
    return math.ceil((t1 - t0) / np.nextafter(dt, math.inf))


def fixed_step_grid(t0: float, t1: float, dt: float, jumps: np.ndarray = ()) -> np.ndarray:
    """Step ends of a fixed-step run, t0 first and t1 last (module doc).

    Without jumps these are diffrax's ``ConstantStepSize`` times: N = ceil((t1 - t0) /
    nextafter(dt)) steps, t_1 = t0 + dt, t_k = t0 + (t1 - t0) (k / N), t_N = t1.
    """
    n = fixed_step_count(t0, t1, dt)
    k = np.arange(n + 1, dtype=np.float64)
    grid = t0 + (t1 - t0) * (k / n)
    grid[0], grid[-1] = t0, t1
    if n > 1:
        grid[1] = t0 + dt
    jumps = np.asarray(jumps, dtype=np.float64)
    if jumps.size == 0:
        return grid
    points = np.concatenate([grid, jumps, np.nextafter(jumps, -math.inf)])
    return np.unique(points[(points >= t0) & (points <= t1)])
