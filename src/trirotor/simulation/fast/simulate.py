"""The numba backend of :func:`trirotor.simulation.simulate`: runs and their Trajectory objects.

Each run is integrated by the generated kernel module of the plant (:mod:`trirotor.simulation.fast.
kernels`), a batch in parallel over the CPU cores (threads running chunks of it through kernels
that release the GIL: ``NUMBA_NUM_THREADS`` of them), with the reference
simulator's options, events and stopping rules; the results become the same
:class:`~trirotor.trajectory.Trajectory` objects, status and message included.
"""

from __future__ import annotations

import contextlib
import math
import subprocess
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba
import numpy as np

from trirotor.model.airframe import preset
from trirotor.model.dynamics import QuaternionModel
from trirotor.model.faults import FaultedPlant
from trirotor.processes import python_process
from trirotor.simulation.fast.kernel_cache import cached_entries, module_path
from trirotor.simulation.fast.kernels import (
    CompiledModel,
    LoweredController,
    compile_model,
    kernel_array,
)
from trirotor.simulation.fast.tableaus import METHODS, RK4
from trirotor.simulation.runs import STATUSES, Runs, SimulationOptions, trajectory
from trirotor.simulation.steps import fixed_step_count
from trirotor.trajectory import Trajectory

__all__ = [
    "WARM_UP_ORDER",
    "WarmingUp",
    "in_threads",
    "integrate_runs",
    "plant_parameters",
    "run_batch",
    "simulate_numba",
    "warm_up",
    "warming_up",
]


def _clip_floor(t1: float) -> float:
    """t1 less 100 ulp: diffrax rounds a step ending above it to t1."""
    c = t1
    for _ in range(100):
        c = float(np.nextafter(c, -math.inf))
    return c


def _settings(opts: Any, t0: float, t1: float) -> tuple[Any, np.ndarray]:
    if opts.solver not in METHODS:
        raise ValueError(
            f"solver: {opts.solver!r} is not available with backend='numba'; use one of "
            f"{sorted(METHODS)}"
        )
    method = METHODS[opts.solver]
    adaptive = opts.dt is None
    dt = 0.0 if adaptive else float(opts.dt)
    n_fixed = 0 if adaptive else fixed_step_count(t0, t1, dt)
    settings = np.array(
        [
            t0, t1, dt, _clip_floor(t1), opts.rtol, opts.atol, n_fixed, opts.max_steps,
            1.0 if adaptive else 0.0, method.order,
        ],
        dtype=np.float64,
    )  # fmt: skip
    return method, settings


CHUNKS_PER_THREAD = 16
"""A batch is cut into about this many chunks per thread, which the threads take in turn: runs
of unequal length still end together, and a chunk's call costs little beside its runs."""


def in_threads(call: Callable[[int, int], None], n: int, threads: int | None = None) -> None:
    """``call(lo, hi)`` over chunks of items 0..n-1, on ``threads`` threads (default:
    ``numba.config.NUMBA_NUM_THREADS``; one: in this thread). ``call`` is a kernel that releases
    the GIL. Ctrl-C in the caller stops the threads taking chunks; those running end theirs."""
    threads = min(numba.config.NUMBA_NUM_THREADS if threads is None else threads, n)
    if threads <= 1:
        call(0, n)
        return
    size = -(-n // (threads * CHUNKS_PER_THREAD))
    starts = iter(range(0, n, size))
    lock, stop = threading.Lock(), threading.Event()

    def worker() -> None:
        while not stop.is_set():
            with lock:
                lo = next(starts, None)
            if lo is None:
                return
            call(lo, min(lo + size, n))

    pool = ThreadPoolExecutor(threads, thread_name_prefix="trirotor-kernel")
    try:
        for future in [pool.submit(worker) for _ in range(threads)]:
            future.result()
    finally:
        stop.set()
        pool.shutdown(wait=False)


def run_batch(
    kernels: CompiledModel,
    lowered: LoweredController,
    x0s: np.ndarray,
    ps: np.ndarray,
    cps: np.ndarray,
    limits: np.ndarray,
    ts: np.ndarray,
    opts: Any,
    t0: float,
    t1: float,
    jumps: np.ndarray,
    lanes: bool | None = None,
) -> dict[str, np.ndarray]:
    """Integrate the runs; the raw kernel outputs (saved t, x, u, r, status, count, stats).
    jumps: the closed loop's jump times in (t0, t1] (:mod:`trirotor.simulation.steps`).

    lanes: integrate the runs in lockstep, LANES at a time (``simulate_lanes``), or one by one
    (``simulate_runs``); default: in lockstep where it applies, RK4 at a fixed step, more
    than one run and no plant faults (the same results either way).
    """
    method, settings = _settings(opts, t0, t1)
    lockstep = method.code == RK4 and opts.dt is not None
    if lanes and not lockstep:
        raise ValueError(
            f"lanes: the lanes kernel takes solver='rk4' at a fixed dt, got {opts.solver!r} "
            f"with dt={opts.dt}"
        )
    faulted = ps.ndim == 3  # one row per phase (plant_parameters)
    if lanes and faulted:
        raise ValueError("lanes: the lanes kernel takes runs without plant faults")
    N, m = x0s.shape
    n = m - 13
    slots = len(ts) + 1
    out = {
        "t": np.empty((N, slots)),
        "x": np.empty((N, slots, m)),
        "u": np.zeros((N, slots, n)),
        "y": np.zeros((N, slots, 3)),
        "r": np.zeros((N, slots, 3)),
        "status": np.zeros(N, dtype=np.int64),
        "count": np.zeros(N, dtype=np.int64),
        "stats": np.zeros((N, 3), dtype=np.int64),
    }
    x0s, ps, cps, limits = map(kernel_array, (x0s, ps, cps, limits))
    kind = int(lowered.kind)
    method_args = (
        kernel_array(ts),
        kernel_array(jumps),
        int(method.code),
        method.a,
        method.b,
        method.b_error,
        method.c,
        bool(method.fsal),
        settings,
    )
    outputs = (
        out["t"], out["x"], out["u"], out["y"], out["r"], out["status"], out["count"],
        out["stats"],
    )  # fmt: skip
    if lanes or (lanes is None and lockstep and N > 1 and not faulted):
        entry, items = "simulate_lanes", -(-N // kernels.module.LANES)  # blocks of LANES runs
        args = (x0s, ps, kind, cps, method_args[0], method_args[1], settings, limits, *outputs)
    else:
        entry, items = "simulate_runs", N
        args = (x0s, ps, kind, cps, *method_args, limits, *outputs)
    kernel = kernels.compiled(entry, 0, 0, *args)
    in_threads(lambda lo, hi: kernel(lo, hi, *args), items)
    return out


def plant_parameters(kernels: CompiledModel, plant: FaultedPlant) -> np.ndarray:
    """The run's plant parameters as the kernels' ``field`` reads them: the kernel parameters
    of the vehicle, or with plant faults one row per phase, its kernel parameters then the time
    it holds from (the first phase's: t = -inf)."""
    phases = [kernels.parameters(m.airframe) for m in plant.models]
    if len(phases) == 1:
        return phases[0]
    starts = np.concatenate([[-math.inf], np.asarray(plant.times, dtype=np.float64)])
    return np.column_stack([np.stack(phases), starts])


def integrate_runs(runs: Runs) -> tuple[dict[str, np.ndarray], list[LoweredController]]:
    """Integrate the runs on the kernels: the raw outputs of :func:`run_batch` and each run's
    lowered controller. All runs share one kernel module (rotor count and conventions) and one
    controller structure."""
    plants, controllers, opts = runs.plants, runs.controllers, runs.options
    plant = plants[0].model
    kernels = compile_model(plant, controller=controllers[0])
    key = (plant.n_inputs, plant.reaction, plant.rotor_drag)
    distinct = {id(p): p for p in plants}.values()  # a sweep repeats its plants
    if any((p.model.n_inputs, p.model.reaction, p.model.rotor_drag) != key for p in distinct):
        raise ValueError("models: every run must have the same rotor count and conventions")
    cache: dict[int, LoweredController] = {}
    lowered = []
    for c in controllers:
        if id(c) not in cache:
            cache[id(c)] = kernels.lower(c)
        lowered.append(cache[id(c)])
    if any(
        lc.kind != lowered[0].kind or lc.params.shape != lowered[0].params.shape for lc in lowered
    ):
        raise ValueError("controllers: every run must have the same controller structure")
    vectors = {id(p): plant_parameters(kernels, p) for p in distinct}
    ps = np.stack([vectors[id(p)] for p in plants])
    cps = np.stack([lc.params for lc in lowered])
    limits = np.array(
        [[f, c, opts.max_position, opts.max_body_rate, opts.alpha_rcond] for f, c in zip(
            runs.floors, runs.ceilings, strict=True)], dtype=np.float64
    )  # fmt: skip
    out = run_batch(
        kernels, lowered[0], runs.x0s, ps, cps, limits, runs.ts, opts, runs.t0, runs.t1,
        runs.jumps,
    )  # fmt: skip
    return out, lowered


def simulate_numba(runs: Runs) -> list[Trajectory]:
    """The runs' Trajectory objects, integrated by :func:`integrate_runs`."""
    out, lowered = integrate_runs(runs)
    trajectories = []
    for i in range(len(runs.x0s)):
        settings = {**runs.records[i], "backend": "numba"}
        n = int(out["count"][i])
        r = out["r"][i, :n] if lowered[i].has_reference else np.zeros((n, 0))
        trajectories.append(
            trajectory(
                out["t"][i, :n].copy(), out["x"][i, :n].copy(), out["u"][i, :n].copy(),
                out["y"][i, :n, : lowered[i].n_outputs].copy(), r.copy(),
                STATUSES[int(out["status"][i])], runs.floors[i], settings, runs.plants[i],
                runs.controllers[i],
            )
        )  # fmt: skip
    return trajectories


WARM_UP_ORDER = (
    ("simulate_runs", 1, False),
    ("simulate_lanes", 2, True),
)
"""The kernels :func:`warm_up` compiles, in this order: (entry, runs, lanes) of the per-run
kernel (single runs and adaptive batches) and the lanes kernel (fixed-step batches)."""


def warm_up(plant: QuaternionModel, *, ready: Callable[[str], None] | None = None) -> CompiledModel:
    """Compile (or load from the disk cache) the kernels ``plant`` runs with, every controller
    kind and method included (one machine-code function serves them all); returns them. Runs
    with plant faults compile their variant when first used (the template's ``field``).
    ``ready(entry)`` is called as each kernel of :data:`WARM_UP_ORDER` is in the cache."""
    kernels = compile_model(plant)
    lowered = kernels.lower(None)
    n = plant.n_inputs
    x0 = np.zeros((1, 13 + n))
    x0[0, 6] = 1.0
    x0[0, 13:] = 1.0
    p = kernels.parameters(plant.airframe)[None]
    limits = np.array([[0.0, math.inf, math.inf, math.inf, -math.inf]])
    opts = SimulationOptions(solver="rk4", dt=1e-3)
    for entry, runs, lanes in WARM_UP_ORDER:
        x0s, ps, cps = (np.repeat(a, runs, axis=0) for a in (x0, p, lowered.params[None]))
        run_batch(
            kernels,
            lowered,
            x0s,
            ps,
            cps,
            np.repeat(limits, runs, axis=0),
            np.zeros(1),
            opts,
            0.0,
            1e-3,
            np.zeros(0),
            lanes,
        )
        if ready is not None:
            ready(entry)
    kernels.rhs(x0[0], np.zeros(n), p[0], np.empty(13 + n))
    return kernels


class WarmingUp:
    """The second process of :func:`warming_up`, which reports each kernel as it is cached (no
    process: every kernel was cached already)."""

    def __init__(self, process: subprocess.Popen | None):
        self.process = process
        self._ready: set[str] = set()

    def wait_for(self, entry: str) -> None:
        """Return once ``entry`` (a name of :data:`WARM_UP_ORDER`) is in the kernel cache, or the
        process has ended (then the caller compiles what is missing itself)."""
        while self.process is not None and entry not in self._ready:
            line = self.process.stdout.readline()
            if not line:
                self.process.wait()
                return
            self._ready.add(line.decode().strip())

    def wait(self, timeout: float | None = None) -> int:
        """Return the process's exit status once every kernel is cached (0) or it failed."""
        return 0 if self.process is None else self.process.wait(timeout)


@contextlib.contextmanager
def warming_up(airframe: str) -> Iterator[WarmingUp]:
    """:func:`warm_up` of the preset ``airframe``'s QuaternionModel in a second process, while
    the caller goes on with other work (numba holds the interpreter while it compiles, so a
    thread would not overlap it); yields a :class:`WarmingUp`, whose ``wait_for(entry)``
    returns once that kernel is in the kernel cache (a failed warm-up only means that the caller
    compiles it itself): a caller flies runs while the lanes kernel still compiles. When every
    kernel of :data:`WARM_UP_ORDER` is in the cache already, no process is started (it would
    only load them, about 3 s of CPU).

    The process is a :func:`~trirotor.processes.python_process`: started without fork, out of
    the terminal's Ctrl-C, killed if the caller leaves first, and gone when the caller dies.
    """
    model = QuaternionModel(preset(airframe))
    path = module_path(model.n_inputs, model.reaction, model.rotor_drag)
    if {entry for entry, _, _ in WARM_UP_ORDER} <= cached_entries(path):
        yield WarmingUp(None)
        return
    script = (
        "from trirotor import QuaternionModel, preset\n"
        "from trirotor.simulation.fast import warm_up\n"
        f"warm_up(QuaternionModel(preset({airframe!r})), ready=lambda e: print(e, flush=True))\n"
    )
    with python_process(script) as proc:
        yield WarmingUp(proc)
