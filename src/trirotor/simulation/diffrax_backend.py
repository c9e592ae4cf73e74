"""The diffrax backend of :func:`~trirotor.simulation.simulate`, the reference: single runs,
batches over initial states and ensembles over parameters, each one compiled call.

Options, events, statuses and messages are those of :mod:`trirotor.simulation.runs`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from trirotor.model.airframe import unnamed
from trirotor.model.faults import FaultedPlant
from trirotor.simulation.runs import EVENTS, Runs, SimulationOptions, trajectory
from trirotor.simulation.steps import fixed_step_grid
from trirotor.trajectory import Trajectory

__all__ = ["simulate_jax", "solve_trees"]

_SOLVERS = {"tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5, "dopri8": diffrax.Dopri8}
_DEFAULTS = {f.name: f.default for f in dataclasses.fields(SimulationOptions)}


class _RK4(diffrax.AbstractERK):
    """Classic fourth-order Runge-Kutta (fixed step)."""

    tableau = diffrax.ButcherTableau(
        c=np.array([0.5, 0.5, 1.0]),
        b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
        b_error=np.zeros(4),
        a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
    )
    interpolation_cls = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k

    def order(self, terms: Any) -> int:
        return 4


SINGLE_RUN_SLOTS = 256
"""A single run saves into at least this many slots (:func:`_save_slots`): runs of one structure
that save at up to 256 times, 31 or 201 alike, share one compiled solve."""

NUMBERS = ("dt", "rtol", "atol", "alpha_rcond", "max_position", "max_body_rate")
"""The options that are numbers of the compiled solve, not its structure: a run with another
step, tolerance or event limit reuses the compiled program (dt 0 stands for adaptive steps)."""


class _Run(eqx.Module):
    plant: FaultedPlant
    controller: Any
    rotor_floor: jax.Array
    rotor_ceiling: jax.Array
    numbers: jax.Array
    """The :data:`NUMBERS` options' values."""
    options: SimulationOptions = eqx.field(static=True)
    """The options, with those of :data:`NUMBERS` at their defaults (dt: whether it is set)."""

    def torques(self, t: jax.Array, x: jax.Array) -> jax.Array:
        if self.controller is None:
            return jnp.zeros(self.plant.model.n_inputs)
        return self.controller(t, x)

    def vector_field(self, t: jax.Array, x: jax.Array, args: Any) -> jax.Array:
        return self.plant.F(t, x, self.torques(t, x))

    def events(self) -> dict[str, Callable]:
        _, _, _, alpha_rcond, max_position, max_body_rate = self.numbers

        def alpha_singular(t, x, args, **kwargs):
            low = jnp.min(jnp.abs(x[13:])) < self.rotor_floor
            if self.controller is not None:
                low = low | (self.controller.singularity_margin(t, x) < alpha_rcond)
            return low

        def non_finite(t, x, args, **kwargs):
            return ~jnp.all(jnp.isfinite(x))

        def divergence(t, x, args, **kwargs):
            return (
                (jnp.linalg.norm(x[0:3]) > max_position)
                | (jnp.linalg.norm(x[10:13]) > max_body_rate)
                | (jnp.max(jnp.abs(x[13:])) > self.rotor_ceiling)
            )

        return {
            "alpha_singular": alpha_singular,
            "non_finite": non_finite,
            "divergence": divergence,
        }

    def solve(self, x0: jax.Array, t0: float, t1: float, ts: jax.Array, steps: jax.Array | None):
        """steps: for fixed steps the grid with the jumps (None: ConstantStepSize), for
        adaptive ones the jump times (None: none); see :mod:`trirotor.simulation.steps`."""
        o = self.options
        dt, rtol, atol = self.numbers[:3]
        solver = _RK4() if o.solver == "rk4" else _SOLVERS[o.solver]()
        if o.dt is not None:
            if steps is None:
                controller, dt0 = diffrax.ConstantStepSize(), dt
            else:
                controller, dt0 = diffrax.StepTo(steps), None
        else:
            controller, dt0 = diffrax.PIDController(rtol=rtol, atol=atol), None
            if steps is not None:
                controller = diffrax.ClipStepSizeController(controller, jump_ts=steps)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(self.vector_field),
            solver,
            t0=t0,
            t1=t1,
            dt0=dt0,
            y0=x0,
            saveat=diffrax.SaveAt(ts=ts, t1=True),
            stepsize_controller=controller,
            event=diffrax.Event(self.events()),
            max_steps=o.max_steps,
            throw=False,
            progress_meter=diffrax.TqdmProgressMeter() if o.progress else diffrax.NoProgressMeter(),
        )
        valid = jnp.isfinite(sol.ts) & jnp.all(jnp.isfinite(sol.ys), axis=-1)
        # Hold the last valid sample in the unused slots so nothing non-finite leaves the solve.
        last = jnp.max(jnp.where(valid, jnp.arange(len(sol.ts)), 0))
        ys = jnp.where(valid[:, None], sol.ys, sol.ys[last])
        times = jnp.where(valid, sol.ts, sol.ts[last])
        u = jax.vmap(self.torques)(times, ys)
        if self.controller is None:
            y = r = jnp.zeros((len(times), 0))
        else:
            y = jax.vmap(self.controller.observe)(times, ys)
            ref = self.controller.reference
            r = jnp.zeros((len(times), 0)) if ref is None else jax.vmap(ref)(times)
        mask = jnp.stack([sol.event_mask[k] for k in EVENTS])
        max_steps = sol.result == diffrax.RESULTS.max_steps_reached
        return times, ys, u, y, r, valid, mask, max_steps


@eqx.filter_jit
def _solve_one(run: _Run, x0, t0, t1, ts, steps):
    return run.solve(x0, t0, t1, ts, steps)


@eqx.filter_jit
def _solve_batch(run: _Run, x0s, t0, t1, ts, steps):
    return jax.vmap(lambda x0: run.solve(x0, t0, t1, ts, steps))(x0s)


@eqx.filter_jit
def _solve_ensemble(dynamic: _Run, static: _Run, x0s, t0, t1, ts, steps):
    def one(d, x0):
        return eqx.combine(d, static).solve(x0, t0, t1, ts, steps)

    return jax.vmap(one)(dynamic, x0s)


def _save_slots(n: int, *, single: bool) -> int:
    """The number of save slots of a solve saving at ``n`` times: a power of two, at least
    :data:`SINGLE_RUN_SLOTS` for a single run (a batch pads at most twofold, its memory)."""
    slots = 1 << max(n - 1, 0).bit_length()
    return max(slots, SINGLE_RUN_SLOTS) if single else slots


def _padded(ts: np.ndarray, slots: int) -> jax.Array:
    """``ts`` with its last time repeated up to ``slots`` times (diffrax saves at
    non-decreasing times; :func:`_trajectories` drops the copies)."""
    return jnp.asarray(np.concatenate([ts, np.full(slots - len(ts), ts[-1])]))


_PER_SLOT = 6
"""The first results of :meth:`_Run.solve` that have a save-slot axis (times, ys, u, y, r,
valid); the event mask and the step-limit flag do not."""


def _trajectories(results, runs: Runs) -> list[Trajectory]:
    """The runs' Trajectories from the solve's results (run, slot, ...): the save slots of
    ``runs.ts`` and the final state (``SaveAt(t1=True)``), the padding dropped."""
    out = []
    keep = np.r_[0 : len(runs.ts), -1]
    results = [np.asarray(r) for r in results]
    results = [r[:, keep] for r in results[:_PER_SLOT]] + results[_PER_SLOT:]
    for i, (times, ys, u, h, r, valid, mask, max_steps) in enumerate(zip(*results, strict=True)):
        n = int(valid.sum())
        fired = [name for name, m in zip(EVENTS, mask, strict=True) if m]
        status = fired[0] if fired else ("max_steps" if max_steps else "completed")
        out.append(
            trajectory(
                times[:n], ys[:n], u[:n], h[:n], r[:n], status, runs.floors[i], runs.records[i],
                runs.plants[i], runs.controllers[i],
            )
        )  # fmt: skip
    return out


def _steps(opts: SimulationOptions, jumps: np.ndarray, t0: float, t1: float) -> jax.Array | None:
    """The ``steps`` argument of :meth:`_Run.solve` (None when the loop has no jumps)."""
    if jumps.size == 0:
        return None
    return jnp.asarray(jumps if opts.dt is None else fixed_step_grid(t0, t1, opts.dt, jumps))


def _split(opts: SimulationOptions) -> tuple[jax.Array, SimulationOptions]:
    """The :data:`NUMBERS` of ``opts`` as an array, and ``opts`` with them at their defaults."""
    numbers = [0.0 if opts.dt is None else opts.dt, *(getattr(opts, k) for k in NUMBERS[1:])]
    defaults = {k: _DEFAULTS[k] for k in NUMBERS[1:]}
    structure = dataclasses.replace(opts, dt=None if opts.dt is None else 1.0, **defaults)
    return jnp.asarray(numbers, dtype=float), structure


def _run_tree(runs: Runs, i: int) -> _Run:
    """Run i's solve pytree (airframe names stripped: one compile per structure)."""
    p, c = runs.plants[i], runs.controllers[i]
    numbers, structure = _split(runs.options)
    return unnamed(_Run(p, c, jnp.asarray(runs.floors[i]), jnp.asarray(runs.ceilings[i]),
                        numbers, structure))  # fmt: skip


def _check_structure(trees: Sequence[_Run]) -> None:
    parts = [eqx.partition(t, eqx.is_array) for t in trees]
    static = parts[0][1]
    if any(
        jax.tree.structure(p[0]) != jax.tree.structure(parts[0][0]) or p[1] != static for p in parts
    ):
        raise ValueError("models, controllers, faults: every run must have the same structure")


def solve_trees(runs: Runs) -> list[_Run]:
    """The solves' pytrees (airframe names stripped: one compile per structure).

    Raises:
        ValueError: if the runs differ in structure (rotor count, conventions, controller
            kind, number of fault times), not only in numbers.
    """
    built: dict[tuple, _Run] = {}  # one tree per distinct run (a sweep repeats its setups)
    trees = []
    for i, key in enumerate(zip(map(id, runs.plants), map(id, runs.controllers), runs.floors,
                                runs.ceilings, strict=True)):  # fmt: skip
        if key not in built:
            built[key] = _run_tree(runs, i)
        trees.append(built[key])
    _check_structure(list(built.values()))
    return trees


def check_structure(runs: Runs) -> None:
    """The check of :func:`solve_trees` without building every run's tree: one run of each
    distinct plant and controller (the event limits are numbers, the same structure in all).

    Raises:
        ValueError: as :func:`solve_trees`.
    """
    first: dict[tuple[int, int], int] = {}
    for i, key in enumerate(zip(map(id, runs.plants), map(id, runs.controllers), strict=True)):
        first.setdefault(key, i)
    if len(first) > 1:
        _check_structure([_run_tree(runs, i) for i in first.values()])


def simulate_jax(runs: Runs, *, batch: bool) -> list[Trajectory]:
    """Integrate the runs with diffrax: one run, a batch over initial states of the same plant
    and controller (``batch``: one vmapped solve), or an ensemble over parameters (one vmapped
    solve over the runs' array leaves)."""
    trees = solve_trees(runs)
    slots = _save_slots(len(runs.ts), single=not batch and len(trees) == 1)
    args = (
        jnp.asarray(runs.t0), jnp.asarray(runs.t1), _padded(runs.ts, slots),
        _steps(runs.options, runs.jumps, runs.t0, runs.t1),
    )  # fmt: skip
    x0s = jnp.asarray(runs.x0s)
    if batch:
        return _trajectories(_solve_batch(trees[0], x0s, *args), runs)
    if len(trees) == 1:
        return _trajectories(
            [np.asarray(r)[None] for r in _solve_one(trees[0], x0s[0], *args)], runs
        )
    parts = [eqx.partition(t, eqx.is_array) for t in trees]
    # stacked on the host: an eager jnp.stack would compile once per leaf shape
    dynamic = jax.tree.map(lambda *leaves: np.stack(leaves), *[p[0] for p in parts])
    return _trajectories(_solve_ensemble(dynamic, parts[0][1], x0s, *args), runs)
