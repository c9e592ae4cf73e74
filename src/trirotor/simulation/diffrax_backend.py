"""Closed-loop simulation on diffrax, single or batched over initial states (one compiled call).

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

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from trirotor.control.base import as_controller
from trirotor.model.airframe import unnamed
from trirotor.model.dynamics import EulerModel, QuaternionModel, quaternion_state_from_euler_state
from trirotor.simulation.steps import closed_loop_jumps, fixed_step_grid
from trirotor.trajectory import Trajectory

__all__ = ["BACKENDS", "EVENTS", "SimulationOptions", "simulate", "simulate_ensemble"]

EVENTS = ("alpha_singular", "non_finite", "divergence")
BACKENDS = ("jax", "numba")

Controller = Callable[[jax.Array, jax.Array], jax.Array]

_SOLVERS = {
    "tsit5": diffrax.Tsit5,
    "dopri5": diffrax.Dopri5,
    "dopri8": diffrax.Dopri8,
    "rk4": None,  # fixed step, below
}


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


@dataclass(frozen=True)
class SimulationOptions:
    """Solver and event settings of :func:`simulate` (all keyword arguments there)."""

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
        if self.solver not in _SOLVERS:
            raise ValueError(f"solver: must be one of {sorted(_SOLVERS)}, got {self.solver!r}")
        if self.solver == "rk4" and self.dt is None:
            raise ValueError("dt: the fixed-step 'rk4' solver needs a step dt > 0 (s)")
        if self.dt is not None and not self.dt > 0:
            raise ValueError(f"dt: must be > 0 s, got {self.dt!r}")
        for name in ("rtol", "atol", "rotor_margin", "max_position", "max_body_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")


class _Run(eqx.Module):
    plant: QuaternionModel
    controller: Any
    rotor_floor: jax.Array
    rotor_ceiling: jax.Array
    options: SimulationOptions = eqx.field(static=True)

    def torques(self, t: jax.Array, x: jax.Array) -> jax.Array:
        if self.controller is None:
            return jnp.zeros(self.plant.n_inputs)
        return self.controller(t, x)

    def vector_field(self, t: jax.Array, x: jax.Array, args: Any) -> jax.Array:
        return self.plant.F(x, self.torques(t, x))

    def events(self) -> dict[str, Callable]:
        o = self.options

        def alpha_singular(t, x, args, **kwargs):
            low = jnp.min(jnp.abs(x[13:])) < self.rotor_floor
            if self.controller is not None:
                low = low | (self.controller.singularity_margin(t, x) < o.alpha_rcond)
            return low

        def non_finite(t, x, args, **kwargs):
            return ~jnp.all(jnp.isfinite(x))

        def divergence(t, x, args, **kwargs):
            return (
                (jnp.linalg.norm(x[0:3]) > o.max_position)
                | (jnp.linalg.norm(x[10:13]) > o.max_body_rate)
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
        solver = _RK4() if o.solver == "rk4" else _SOLVERS[o.solver]()
        if o.dt is not None:
            if steps is None:
                controller, dt0 = diffrax.ConstantStepSize(), o.dt
            else:
                controller, dt0 = diffrax.StepTo(steps), None
        else:
            controller, dt0 = diffrax.PIDController(rtol=o.rtol, atol=o.atol), None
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


def _message(status: str, t_end: float, x_end: np.ndarray, floor: float) -> str:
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


def _trajectories(results, floors, record) -> list[Trajectory]:
    out = []
    results = [np.asarray(r) for r in results]
    for (times, ys, u, h, r, valid, mask, max_steps), floor in zip(
        zip(*results, strict=True), floors, strict=True
    ):
        n = int(valid.sum())
        times, ys, u, h, r = times[:n], ys[:n], u[:n], h[:n], r[:n]
        fired = [name for name, m in zip(EVENTS, mask, strict=True) if m]
        status = fired[0] if fired else ("max_steps" if max_steps else "completed")
        out.append(
            Trajectory(
                t=times,
                x=ys,
                u=u,
                output=h,
                reference=r,
                status=status,
                message=_message(status, float(times[-1]), ys[-1], floor),
                settings=record,
            )
        )
    return out


def _prepare(model, x0, t_span, saveat, options):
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


def _run(plant, controller, x0: np.ndarray, opts: SimulationOptions) -> tuple[_Run, float]:
    """The solve's pytree (airframe names stripped: one compile per structure); events are
    relative to the largest initial rotor speed."""
    speeds = float(np.abs(np.atleast_2d(x0)[:, 13:]).max())
    floor = opts.rotor_margin * speeds
    ceiling = opts.max_rotor_factor * max(speeds, 1.0)
    return unnamed(_Run(plant, controller, jnp.asarray(floor), jnp.asarray(ceiling), opts)), floor


def _steps(opts: SimulationOptions, jumps: np.ndarray, t0: float, t1: float) -> jax.Array | None:
    """The ``steps`` argument of :meth:`_Run.solve` (None when the loop has no jumps)."""
    if jumps.size == 0:
        return None
    return jnp.asarray(jumps if opts.dt is None else fixed_step_grid(t0, t1, opts.dt, jumps))


def _check_backend(backend: str) -> None:
    if backend not in BACKENDS:
        raise ValueError(f"backend: must be one of {BACKENDS}, got {backend!r}")


def _record(opts, plant, t0, t1, jumps, settings):
    return {
        "solver": opts.solver, "rtol": opts.rtol, "atol": opts.atol, "dt": opts.dt,
        "t_span": [t0, t1], "jump_times": jumps.tolist(), "reaction": plant.reaction,
        "rotor_drag": plant.rotor_drag, "airframe": plant.airframe.name, **(settings or {}),
    }  # fmt: skip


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
    **options: Any,
) -> Trajectory | list[Trajectory]:
    """Simulate ``model`` under ``controller(t, x) -> u`` from ``x0`` over ``t_span``.

    Args:
        model: the plant; an :class:`EulerModel` is integrated in its quaternion form.
        controller: e.g. an :class:`~trirotor.control.OutputZeroing`; None applies zero torque.
        x0: a state of ``model``, or an array of them (N, n): a batch, solved by one
            ``jax.vmap``-ed compiled call.
        t_span: (t0, t1) in s.
        saveat: number of equally spaced save times, or the times themselves.
        settings: extra entries recorded on the Trajectory (e.g. the scenario).
        backend: ``"jax"`` (diffrax, the reference) or ``"numba"``: generated CPU kernels with
            the same methods (tsit5, dopri5, rk4), events and results, batches in parallel
            (:mod:`trirotor.simulation.fast`; controllers as ``trirotor.simulation.fast.lower``
            supports them).
        jump_times: times (s) where ``controller`` is discontinuous, besides those of its
            ``reference`` (a switch): no step evaluates the law across one
            (:mod:`trirotor.simulation.steps`).
        **options: :class:`SimulationOptions` fields (solver, rtol, atol, dt, event limits,
            progress: a progress bar for single runs of the jax backend).

    Returns:
        A :class:`Trajectory`, or a list of them for a batch. A run stopped by an event ends at
        the event time, with ``status`` and ``message`` saying why.
    """
    _check_backend(backend)
    controller = as_controller(controller)
    opts, plant, x0, t0, t1, ts = _prepare(model, x0, t_span, saveat, options)
    run, floor = _run(plant, controller, x0, opts)
    jumps = closed_loop_jumps([controller], t0, t1, jump_times)
    record = _record(opts, plant, t0, t1, jumps, settings)
    if backend == "numba":
        from trirotor.simulation.fast.simulate import simulate_numba

        x0s = np.atleast_2d(x0)
        N, ceiling = len(x0s), float(run.rotor_ceiling)
        out = simulate_numba(
            [plant] * N, [controller] * N, x0s, t0, t1, ts, opts, [floor] * N, [ceiling] * N,
            record, jumps,
        )  # fmt: skip
        return out if x0.ndim == 2 else out[0]
    args = (jnp.asarray(t0), jnp.asarray(t1), jnp.asarray(ts), _steps(opts, jumps, t0, t1))
    if x0.ndim == 2:
        results = _solve_batch(run, jnp.asarray(x0), *args)
        return _trajectories(results, [floor] * len(x0), record)
    results = [np.asarray(r)[None] for r in _solve_one(run, jnp.asarray(x0), *args)]
    return _trajectories(results, [floor], record)[0]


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
    **options: Any,
) -> list[Trajectory]:
    """Batch over parameters: run i simulates ``models[i]`` under ``controllers[i]`` from
    ``x0s[i]``, all in one ``jax.vmap``-ed compiled call. Models and controllers must share their
    structure (same rotor count, conventions and controller kind) and differ only in numbers, e.g.
    airframes made with ``eqx.tree_at`` and controllers designed on each. ``backend="numba"``
    runs them in parallel on the CPU cores instead, with one parameter vector per run. Every run
    steps onto the jump times of all (``jump_times`` and the controllers' references)."""
    _check_backend(backend)
    if not len(models) == len(controllers) == len(x0s):
        raise ValueError(
            f"models, controllers, x0s: need equal lengths, got {len(models)}, "
            f"{len(controllers)}, {len(x0s)}"
        )
    controllers = [as_controller(c) for c in controllers]
    prepared = [_prepare(m, x, t_span, saveat, options) for m, x in zip(models, x0s, strict=True)]
    opts, _, _, t0, t1, ts = prepared[0]
    runs, floors = [], []
    for (_, plant, x0, *_), controller in zip(prepared, controllers, strict=True):
        speeds = np.abs(x0[13:]).max()
        floors.append(opts.rotor_margin * speeds)
        runs.append(
            unnamed(
                _Run(
                    plant,
                    controller,
                    jnp.asarray(floors[-1]),
                    jnp.asarray(opts.max_rotor_factor * max(speeds, 1.0)),
                    opts,
                )
            )
        )
    parts = [eqx.partition(r, eqx.is_array) for r in runs]
    static = parts[0][1]
    if any(
        jax.tree.structure(p[0]) != jax.tree.structure(parts[0][0]) or p[1] != static for p in parts
    ):
        raise ValueError("models, controllers: every run must have the same structure")
    jumps = closed_loop_jumps(controllers, t0, t1, jump_times)
    record = _record(opts, prepared[0][1], t0, t1, jumps, settings)
    if backend == "numba":
        from trirotor.simulation.fast.simulate import simulate_numba

        plants = [p[1] for p in prepared]
        x0s = np.stack([p[2] for p in prepared])
        ceilings = [float(r.rotor_ceiling) for r in runs]
        return simulate_numba(
            plants, list(controllers), x0s, t0, t1, ts, opts, floors, ceilings, record, jumps
        )
    dynamic = jax.tree.map(lambda *leaves: jnp.stack(leaves), *[p[0] for p in parts])
    x0 = jnp.stack([jnp.asarray(p[2]) for p in prepared])
    results = _solve_ensemble(
        dynamic, static, x0, jnp.asarray(t0), jnp.asarray(t1), jnp.asarray(ts),
        _steps(opts, jumps, t0, t1),
    )  # fmt: skip
    return _trajectories(results, floors, record)
