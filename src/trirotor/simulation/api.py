"""The front door: ``simulate`` and ``simulate_ensemble`` validate, then hand the runs to the
diffrax backend (the reference) or the numba fast path; both return the same Trajectory objects.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Literal

import jax
import numpy as np

from trirotor.control.base import as_controller
from trirotor.errors import InputError
from trirotor.model.dynamics import EulerModel, QuaternionModel
from trirotor.model.faults import Fault, faulted_plant
from trirotor.simulation import diffrax_backend
from trirotor.simulation.runs import BACKENDS, Runs, prepare, record, rotor_limits
from trirotor.simulation.steps import closed_loop_jumps
from trirotor.trajectory import Trajectory

__all__ = ["ensemble_runs", "simulate", "simulate_ensemble"]

Controller = Callable[[jax.Array, jax.Array], jax.Array]


def _check_backend(backend: str) -> None:
    if backend not in BACKENDS:
        raise ValueError(f"backend: must be one of {BACKENDS}, got {backend!r}")


def _dispatch(runs: Runs, backend: str, *, batch: bool) -> list[Trajectory]:
    if backend == "numba":
        from trirotor.simulation.fast.simulate import simulate_numba  # numba: only when asked

        return simulate_numba(runs)
    return diffrax_backend.simulate_jax(runs, batch=batch)


def simulate(
    model: QuaternionModel | EulerModel,
    controller: Controller | None,
    x0: Sequence[float] | np.ndarray,
    t_span: tuple[float, float],
    *,
    saveat: int | Sequence[float] = 201,
    settings: dict[str, Any] | None = None,
    backend: Literal["jax", "numba"] = "jax",
    jump_times: Sequence[float] = (),
    faults: Sequence[Fault] = (),
    **options: Any,
) -> Trajectory | list[Trajectory]:
    """Simulate ``model`` under ``controller(t, x) -> u`` from ``x0`` over ``t_span``.

    Args:
        model: the plant; an :class:`EulerModel` is integrated in its quaternion form.
        controller: a :class:`~trirotor.control.base.Controller` (e.g. output zeroing), a plain
            function u(t, x) (jax backend only), or None for zero torque.
        x0: a state of ``model``, or an array of them (N, n): a batch, solved by one
            ``jax.vmap``-ed compiled call.
        t_span: (t0, t1) in s.
        saveat: number of equally spaced save times, or the times themselves.
        settings: extra entries recorded on the Trajectory (e.g. the scenario).
        backend: ``"jax"`` (diffrax, the reference) or ``"numba"``: kernels generated from the
            model and the law, with the same methods (tsit5, dopri5, rk4), events and results,
            batches in parallel (:mod:`trirotor.simulation.fast`).
        jump_times: times (s) where ``controller`` is discontinuous, besides those of its
            ``reference`` (a switch): no step evaluates the law across one
            (:mod:`trirotor.simulation.steps`).
        faults: plant faults (:class:`~trirotor.model.faults.PropellerLost`,
            :class:`~trirotor.model.faults.LossOfEffectiveness`): from each fault's time on the
            plant is the degraded vehicle; the steps land on the fault times.
        **options: :class:`~trirotor.simulation.runs.SimulationOptions` fields (solver, rtol,
            atol, dt, event limits, progress: a progress bar for single runs of the jax backend).

    Returns:
        A :class:`Trajectory`, or a list of them for a batch. A run stopped by an event ends at
        the event time, with ``status`` and ``message`` saying why.
    """
    _check_backend(backend)
    controller = as_controller(controller)
    opts, plant, x0, t0, t1, ts = prepare(model, x0, t_span, saveat, options)
    faulted = faulted_plant(plant, faults)
    floors, ceilings = rotor_limits(x0, opts)  # one pair for a batch: its largest speed's
    floor, ceiling = float(floors.max()), float(ceilings.max())
    jumps = closed_loop_jumps([controller], t0, t1, [*jump_times, *faulted.times.tolist()])
    x0s = np.atleast_2d(x0)
    N = len(x0s)
    runs = Runs(
        [faulted] * N, [controller] * N, x0s, t0, t1, ts, opts, [floor] * N, [ceiling] * N, jumps,
        [record(opts, plant, t0, t1, jumps, settings, faults)] * N,
    )  # fmt: skip
    out = _dispatch(runs, backend, batch=x0.ndim == 2)
    return out if x0.ndim == 2 else out[0]


def simulate_ensemble(
    models: Sequence[QuaternionModel],
    controllers: Sequence[Controller | None],
    x0s: Sequence[Sequence[float]] | np.ndarray,
    t_span: tuple[float, float],
    *,
    saveat: int | Sequence[float] = 201,
    settings: dict[str, Any] | None = None,
    backend: Literal["jax", "numba"] = "jax",
    jump_times: Sequence[float] = (),
    faults: Sequence[Sequence[Fault]] | None = None,
    **options: Any,
) -> list[Trajectory]:
    """Batch over parameters: run i simulates ``models[i]`` under ``controllers[i]`` from
    ``x0s[i]``, all in one ``jax.vmap``-ed compiled call. Models and controllers must share their
    structure (same rotor count, conventions and controller kind) and differ only in numbers, e.g.
    airframes made with ``eqx.tree_at`` and controllers designed on each. ``backend="numba"``
    runs them in parallel on the CPU cores instead, with one parameter vector per run.
    ``faults[i]``: run i's plant faults (see :func:`simulate`; every run needs as many distinct
    fault times). Every run steps onto the jump times of all (``jump_times``, the controllers'
    and the faults')."""
    _check_backend(backend)
    runs = ensemble_runs(
        models, controllers, x0s, t_span, saveat=saveat, settings=settings,
        jump_times=jump_times, faults=faults, **options,
    )  # fmt: skip
    return _dispatch(runs, backend, batch=False)


def ensemble_runs(
    models: Sequence[QuaternionModel],
    controllers: Sequence[Controller | None],
    x0s: Sequence[Sequence[float]] | np.ndarray,
    t_span: tuple[float, float],
    *,
    saveat: int | Sequence[float] = 201,
    settings: dict[str, Any] | None = None,
    jump_times: Sequence[float] = (),
    faults: Sequence[Sequence[Fault]] | None = None,
    **options: Any,
) -> Runs:
    """The validated runs of :func:`simulate_ensemble` (same arguments, no backend), for a
    backend to integrate."""
    if not len(models) == len(controllers) == len(x0s):
        raise ValueError(
            f"models, controllers, x0s: need equal lengths, got {len(models)}, "
            f"{len(controllers)}, {len(x0s)}"
        )
    faults = [()] * len(models) if faults is None else list(faults)
    if len(faults) != len(models):
        raise InputError(f"faults: need one list per run ({len(models)}), got {len(faults)}")
    controllers = [as_controller(c) for c in controllers]
    groups: dict[int, list[int]] = {}  # the runs of each distinct model, validated together
    for i, m in enumerate(models):
        groups.setdefault(id(m), []).append(i)
    plants: list[Any] = [None] * len(models)
    states: list[Any] = [None] * len(models)
    for rows in groups.values():
        try:
            x = np.stack([np.asarray(x0s[i], dtype=float) for i in rows])
        except (TypeError, ValueError):  # not numbers, or shapes that differ: each run's error
            for i in rows:
                prepare(models[i], x0s[i], t_span, saveat, options)
            raise
        opts, plant, x, t0, t1, ts = prepare(models[rows[0]], x, t_span, saveat, options)
        intact = faulted_plant(plant)  # one plant object for the group's fault-free runs
        for i, state in zip(rows, x, strict=True):
            plants[i] = faulted_plant(plant, faults[i]) if faults[i] else intact
            states[i] = state
    x0s = np.stack(states)
    floors, ceilings = rotor_limits(x0s, opts)
    distinct = {id(p): p for p in plants}.values()
    fault_times = [t for p in distinct for t in p.times.tolist()]
    jumps = closed_loop_jumps(controllers, t0, t1, [*jump_times, *fault_times])
    intact_records: dict[int, dict[str, Any]] = {}  # one record per fault-free plant, made once
    records = []
    for p, f in zip(plants, faults, strict=True):
        if f:
            records.append(record(opts, p.model, t0, t1, jumps, settings, f))
            continue
        if id(p) not in intact_records:
            intact_records[id(p)] = record(opts, p.model, t0, t1, jumps, settings)
        records.append(intact_records[id(p)])
    runs = Runs(
        plants, controllers, x0s, t0, t1, ts, opts, floors.tolist(),
        ceilings.tolist(), jumps, records,
    )  # fmt: skip
    diffrax_backend.check_structure(runs)  # the same structure check for both backends
    return runs
