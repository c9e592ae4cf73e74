"""`trirotor bench`: the numba fast path against the baselines, in one process and one run.

Cases (issue #7):

- closed loop, 100 s at 1 ms RK4 steps: ``h2-spiral`` (output zeroing on ``stable``) and
  ``relaxed-hover-move`` (relaxed-hover LQR on ``paper``); the fast path against the numpy RK4
  loop, scipy's solve_ivp at the fast path's accuracy (its default method RK45 and its
  eighth-order DOP853, both restarted at the reference switch), and the JAX reference
  simulator; for context also the fast path's adaptive Tsit5 at that accuracy;
- open loop from the ``paper`` preset's spinning hover (perturbed, zero motor torque), 1 s: the
  fast path's RK4 per step against MuJoCo's RK4 (thrust and drag applied each step);
- batched closed loop: ``h2-spiral`` from many initial states, both cores: the per-run batch
  kernel against the lanes kernel (runs in lockstep), and a sweep of as many runs through a
  2-worker Dask LocalCluster against the raw lanes kernel;
- compile time of the fast path: first call in a fresh process, and a second process that finds
  the kernels in the disk cache;
- achieved floating-point throughput: generated-code operation count x steps / time, against an
  estimate of the machine's peak.

Every accuracy is the state error against the tight-tolerance reference trajectory of
:mod:`benchmarks.measure` (:mod:`benchmarks.open_loop` for the open-loop case). The table and
the files are :mod:`benchmarks.run`'s.
"""

from __future__ import annotations

import functools
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import measure
from benchmarks.open_loop import open_loop_case, open_loop_reference
from trirotor.simulation import simulate
from trirotor.simulation.steps import closed_loop_jumps, fixed_step_count

__all__ = ["SOLVE_IVP_METHODS", "Budget", "run_benchmarks"]

SOLVE_IVP_METHODS = ("RK45", "DOP853")
"""solve_ivp's default method and its highest-order one (the fewest evaluations here)."""


class Budget:
    """Sizes of the runs: the full benchmark, or a quick one that only checks the machinery."""

    def __init__(self, quick: bool):
        self.quick = quick
        self.duration = 5.0 if quick else 100.0
        self.dt = 1e-3
        self.batch = 200 if quick else 10_000
        self.batch_duration = 0.2 if quick else 1.0
        self.repeat = 1 if quick else 3


def _best_of(repeat: int, fn) -> tuple[float, Any]:
    best, out = math.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def fast_closed_loop(name: str, budget: Budget, n_save: int = 1001) -> dict[str, Any]:
    """The fast path (numba RK4 at dt) on a scenario's closed loop, after compilation."""
    plant, controller, x0 = measure.scenario(name)
    _, x_ref = measure.reference_trajectory(name, budget.duration, n_save)
    ts = np.linspace(0.0, budget.duration, n_save)

    def run():
        return simulate(
            plant,
            controller,
            x0,
            (0.0, budget.duration),
            saveat=ts,
            solver="rk4",
            dt=budget.dt,
            backend="numba",
        )

    start = time.perf_counter()
    run()
    first = time.perf_counter() - start
    wall, traj = _best_of(budget.repeat, run)
    steps = measure.rk4_steps(name, budget.duration, budget.dt)
    return {
        "scenario": name,
        "duration": budget.duration,
        "dt": budget.dt,
        "steps": steps,
        "first_call": first,
        "wall_time": wall,
        "time_per_step": wall / steps,
        "errors": measure.state_errors(traj.x[:n_save], x_ref),
    }


def fast_adaptive(
    name: str,
    budget: Budget,
    target_error: float,
    rtols: tuple[float, ...] = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12),
    n_save: int = 1001,
) -> dict[str, Any]:
    """The fast path's adaptive Tsit5 at the loosest rtol (atol = rtol) whose error is at most
    ``target_error`` (the RK4 run's): the fast path at equal accuracy, for context. ``chosen``
    is None if no rtol reached it."""
    plant, controller, x0 = measure.scenario(name)
    _, x_ref = measure.reference_trajectory(name, budget.duration, n_save)
    ts = np.linspace(0.0, budget.duration, n_save)
    for rtol in rtols:

        def run(rtol: float = rtol):
            return simulate(plant, controller, x0, (0.0, budget.duration), saveat=ts,
                            solver="tsit5", rtol=rtol, atol=rtol, backend="numba")  # fmt: skip

        traj = run()
        if traj.status != "completed":
            continue
        errors = measure.state_errors(traj.x[:n_save], x_ref)
        if errors["error"] <= target_error:
            wall, _ = _best_of(budget.repeat, run)
            return {"solver": "tsit5", "chosen": {"rtol": rtol, "wall_time": wall,
                                                   "errors": errors}}  # fmt: skip
    return {"solver": "tsit5", "chosen": None}


def fast_open_loop(
    budget: Budget, duration: float = 1.0, n_save: int = 11, timed: float = 15.0
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The fast path's RK4 on the open-loop case (zero torque), and bare RK4 loops beside it.

    The fast path: its error over ``duration``, its time per step from a ``timed``-second run
    less a one-step run, over the steps between them (so the per-call overhead of ``simulate``,
    reported apart, does not count as stepping; the rotors spin down meanwhile, so the
    rotor-floor event is set below where they get to). The bare loops
    (:func:`benchmarks.sympy_cse.rk4_loop`, the same steps, no events, limits or saving): on the
    fast path's generated ``rhs`` and on the sympy-with-CSE baselines, parametric (the
    airframe's numbers read from a vector, as the kernels read theirs) and folded (this
    airframe's numbers substituted before CSE), with the largest difference of their final
    states from the fast rhs's, relative to its largest entry. Every timing is the best of
    rounds in which all of them run in turn (the machine's speed drifts within minutes).
    """
    from benchmarks.sympy_cse import rk4_loop, sympy_rhs
    from trirotor.simulation.fast import compile_model

    plant, x0, _ = open_loop_case("paper")
    ts = np.linspace(0.0, duration, n_save)
    _, x_ref = open_loop_reference("paper", True, duration, n_save, zero_torque=True)

    def run(t1: float, saveat: Any, rotor_margin: float = 0.01):
        return simulate(plant, None, x0, (0.0, t1), saveat=saveat, solver="rk4", dt=budget.dt,
                        backend="numba", rotor_margin=rotor_margin)  # fmt: skip

    traj = run(duration, ts)
    steps = fixed_step_count(0.0, timed, budget.dt)
    kernels = compile_model(plant)
    bare = {"fast_rhs": (kernels.rhs, kernels.parameters(plant.airframe))}
    for folded in (False, True):
        bare["sympy_folded" if folded else "sympy_parametric"] = sympy_rhs(
            plant.airframe, folded=folded, reaction=plant.reaction, rotor_drag=plant.rotor_drag
        )
    x, u = np.asarray(x0, dtype=np.float64), np.zeros(plant.n_inputs)
    loops = {name: (rk4_loop(f), p) for name, (f, p) in bare.items()}
    for loop, p in loops.values():
        loop(x, u, p, budget.dt, 1)  # compiled before the timings
    cases = {
        "long": lambda: run(timed, 2, rotor_margin=1e-12),
        "call": lambda: run(budget.dt, 2, rotor_margin=1e-12),
        **{name: functools.partial(loop, x, u, p, budget.dt, steps)
           for name, (loop, p) in loops.items()},
    }  # fmt: skip
    best, last = dict.fromkeys(cases, math.inf), {}
    rounds = 3 if budget.quick else 20
    for _ in range(rounds):
        for name, case in cases.items():
            start = time.perf_counter()
            last[name] = case()
            best[name] = min(best[name], time.perf_counter() - start)
    if last["long"].status != "completed":
        raise RuntimeError(f"open-loop timing run stopped: {last['long'].message}")
    x_fast = last["fast_rhs"]
    fast = {
        "duration": duration,
        "timed_duration": timed,
        "steps": steps,
        "wall_time": best["long"],
        "one_step_call": best["call"],
        "time_per_step": (best["long"] - best["call"]) / (steps - 1),
        "errors": measure.state_errors(traj.x[:n_save], x_ref),
    }
    loops_out = {
        "steps": steps,
        "rounds": rounds,
        **{name: best[name] / steps for name in bare},
        "max_difference": max(
            float(np.max(np.abs(last[name] - x_fast)) / np.max(np.abs(x_fast))) for name in bare
        ),
    }
    return fast, loops_out


def mujoco_open_loop(budget: Budget, duration: float = 1.0, n_save: int = 11) -> dict[str, Any]:
    """MuJoCo RK4 on the same open-loop case (zero torque), forces applied each step."""
    from benchmarks.mujoco_baseline import MujocoVehicle

    plant, x0, torques = open_loop_case("paper")
    zero = np.zeros_like(torques)
    _, x_ref = open_loop_reference("paper", True, duration, n_save, zero_torque=True)
    vehicle = MujocoVehicle(plant.airframe, budget.dt)
    n = round(duration / budget.dt)
    every = round(n / (n_save - 1))
    wall, out = _best_of(max(budget.repeat, 3), lambda: vehicle.run(x0, zero, n, save_every=every))
    return {
        "duration": duration,
        "steps": n,
        "wall_time": wall,
        "time_per_step": wall / n,
        "bare_mj_step": vehicle.time_bare_steps(x0, zero, n),
        "errors": measure.state_errors(out.x[:n_save], x_ref),
    }


def _raw_batch(X: np.ndarray, duration: float, dt: float):
    """run(lanes) -> (seconds, raw outputs): the batch kernel alone (no Trajectory objects) on
    ``h2-spiral`` from the states X, by the lanes kernel or the per-run one."""
    from trirotor.simulation.fast import compile_model
    from trirotor.simulation.fast.simulate import run_batch
    from trirotor.simulation.runs import SimulationOptions, rotor_limits

    plant, controller, _ = measure.scenario("h2-spiral")
    kernels = compile_model(plant, controller=controller)
    lowered = kernels.lower(controller)
    opts = SimulationOptions(solver="rk4", dt=dt)
    N = len(X)
    ps = np.tile(kernels.parameters(plant.airframe), (N, 1))
    cps = np.tile(lowered.params, (N, 1))
    events = (opts.max_position, opts.max_body_rate, opts.alpha_rcond)
    limits = np.column_stack([*rotor_limits(X, opts), *(np.full(N, v) for v in events)])
    jumps = np.asarray(closed_loop_jumps([controller], 0.0, duration), dtype=float)
    ts = np.array([0.0, duration])

    def run(lanes: bool):
        start = time.perf_counter()
        out = run_batch(kernels, lowered, X, ps, cps, limits, ts, opts, 0.0, duration, jumps,
                        lanes)  # fmt: skip
        return time.perf_counter() - start, out

    return run


def fast_batch(budget: Budget) -> dict[str, Any]:
    """``h2-spiral`` from ``budget.batch`` perturbed initial states on all cores: the raw batch
    kernels, per run (``simulate_runs``) and in lockstep (``simulate_lanes``), alternated, best
    of ``budget.repeat`` each; then through ``simulate()`` (lanes, Trajectory objects
    included)."""
    plant, controller, x0 = measure.scenario("h2-spiral")
    rng = np.random.default_rng(0)
    X = np.tile(x0, (budget.batch, 1))
    X[:, 0:3] += rng.normal(scale=0.2, size=(budget.batch, 3))
    X[:, 3:6] += rng.normal(scale=0.1, size=(budget.batch, 3))
    steps = fixed_step_count(0.0, budget.batch_duration, budget.dt)
    state_steps = budget.batch * steps
    raw = _raw_batch(X, budget.batch_duration, budget.dt)
    _raw_batch(X[:2], 0.01, budget.dt)(True)  # compiled (or loaded) before the timings
    _raw_batch(X[:2], 0.01, budget.dt)(False)
    best = {True: math.inf, False: math.inf}
    outs = {}
    for _ in range(budget.repeat):
        for lanes in (False, True):
            wall, outs[lanes] = raw(lanes)
            best[lanes] = min(best[lanes], wall)
    identical = all(np.array_equal(outs[True][k], outs[False][k]) for k in outs[False])

    def run():
        return simulate(
            plant,
            controller,
            X,
            (0.0, budget.batch_duration),
            saveat=2,
            solver="rk4",
            dt=budget.dt,
            backend="numba",
        )

    wall, runs = _best_of(1, run)
    kernels = {
        name: {"wall_time": best[lanes], "state_steps_per_second": state_steps / best[lanes]}
        for name, lanes in (("per_run", False), ("lanes", True))
    }
    return {
        "runs": budget.batch,
        "duration": budget.batch_duration,
        "steps_per_run": steps,
        "cores": os.cpu_count(),
        **kernels,
        "lanes_speedup": best[False] / best[True],
        "lanes_identical": identical,
        "completed": sum(r.status == "completed" for r in runs),
        "wall_time": wall,
        "state_steps_per_second": state_steps / wall,
    }


def _rows_per_chunk(side: int, workers: int, chunks: int) -> int:
    """Rows of the side x side grid per chunk: the divisor of ``side`` nearest ``side /
    chunks`` that makes the chunks a multiple of ``workers`` (no worker idles at the end)."""
    fits = [r for r in range(1, side + 1) if side % r == 0 and (side // r) % workers == 0]
    return min(fits or [1], key=lambda r: abs(r - side / chunks))


def sweep_throughput(budget: Budget, workers: int = 2, chunks: int = 16) -> dict[str, Any]:
    """A roll x pitch sweep of ``h2-spiral`` (``budget.batch`` runs, RK4 at ``budget.dt`` over
    ``budget.batch_duration``, in about ``chunks`` chunks, a multiple of ``workers``) through a
    ``workers``-worker LocalCluster on 127.0.0.1, from the
    call of :func:`trirotor.sweeps.sweep` to its opened store; the cluster is started before
    the timing, and its workers have run a sweep of the same shape under another name (they
    have loaded the kernels and JAX has compiled the chunk's per-shape helpers, initial
    attitudes and metrics, as the raw kernel is timed compiled). Its workers are
    those of the embedded cluster of ``trirotor sweep`` (single-threaded processes, one numba
    thread each); against the raw lanes kernel on the same runs in this process. The two
    alternate, best of ``budget.repeat`` each (each sweep under a new name: a new store)."""
    import tempfile

    from distributed import Client, LocalCluster

    from trirotor.sweeps import Grid, Metrics, SweepSpec, sweep
    from trirotor.sweeps.chunk import initial_states
    from trirotor.sweeps.plan import make_plan
    from trirotor.sweeps.run import WORKER_ENV

    side = math.isqrt(budget.batch)
    steps = fixed_step_count(0.0, budget.batch_duration, budget.dt)
    per_chunk = side * _rows_per_chunk(side, workers, chunks)

    def spec(n: int, name: str) -> SweepSpec:
        axes = tuple(Grid(f"state.{a}_deg", -10.0, 10.0, n) for a in ("roll", "pitch"))
        overrides = {"duration": budget.batch_duration, "saveat": 11, "solver.solver": "rk4",
                     "solver.dt": budget.dt}  # fmt: skip
        metrics = Metrics(keep=("status", "final_position_error", "final_tilt_deg"))
        return SweepSpec("h2-spiral", axes, overrides, metrics, per_chunk, name)

    plan = make_plan(spec(side, "bench"))
    setup = plan.scenario.setup()
    points = [(i, j) for i in range(side) for j in range(side)]
    X = initial_states(plan, [setup] * len(points), points)
    raw = _raw_batch(X, budget.batch_duration, budget.dt)
    raw(True)  # compiled (or loaded) before the timings
    raw_wall = wall = math.inf
    with (
        tempfile.TemporaryDirectory() as tmp,
        LocalCluster(
            n_workers=workers, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
            env=WORKER_ENV,
        ) as cluster,
        Client(cluster),
    ):  # fmt: skip
        address = cluster.scheduler_address
        start = time.perf_counter()
        sweep(spec(side, "warm-up"), Path(tmp) / "warm.zarr", scheduler=address)
        first = time.perf_counter() - start
        for k in range(budget.repeat):
            raw_wall = min(raw_wall, raw(True)[0])
            start = time.perf_counter()
            result = sweep(spec(side, f"bench-{k}"), Path(tmp) / f"bench-{k}.zarr",
                           scheduler=address)  # fmt: skip
            wall = min(wall, time.perf_counter() - start)
            completed = int((result["status"].values == 0).sum())
    state_steps = side * side * steps
    return {
        "runs": side * side,
        "steps_per_run": steps,
        "workers": workers,
        "runs_per_chunk": per_chunk,
        "chunks": plan.grid[0] * plan.grid[1],
        "completed": completed,
        "first_sweep_wall_time": first,
        "wall_time": wall,
        "state_steps_per_second": state_steps / wall,
        "raw_lanes_wall_time": raw_wall,
        "raw_lanes_state_steps_per_second": state_steps / raw_wall,
        "fraction_of_raw": raw_wall / wall,
    }


_COMPILE_PROBE = """
import time, sys
start = time.perf_counter()
from trirotor.files import write_text_atomic
from trirotor.scenarios import load_scenario
from trirotor.simulation import simulate
plant, controller, x0 = load_scenario("h2-spiral").build()
ready = time.perf_counter()
simulate(plant, controller, x0, (0.0, 0.01), saveat=2, solver="rk4", dt=1e-3, backend="numba")
print(time.perf_counter() - ready)
"""


def compile_times(cache: Path) -> dict[str, Any]:
    """Time to the first fast-path result in a fresh process with an empty kernel cache, then in
    a second process that finds the kernels on disk (controller design excluded)."""
    env = {**os.environ, "TRIROTOR_CACHE_DIR": str(cache)}
    times = []
    for _ in range(2):
        out = subprocess.run(
            [sys.executable, "-c", _COMPILE_PROBE],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        times.append(float(out.stdout.strip().splitlines()[-1]))
    return {"first_process": times[0], "second_process": times[1], "cache": str(cache)}


def peak_flops() -> dict[str, Any]:
    """Estimated double-precision peak: cores x clock x flops per cycle (2 FMA units, the
    widest vector the CPU flags show)."""
    flags, mhz = "", None
    try:
        text = Path("/proc/cpuinfo").read_text()
        flags = next((ln for ln in text.splitlines() if ln.startswith("flags")), "")
        mhz = float(next(ln for ln in text.splitlines() if ln.startswith("cpu MHz")).split(":")[1])
    except (OSError, StopIteration, ValueError):
        pass
    width = 8 if "avx512f" in flags else 4 if "avx2" in flags else 2
    per_cycle = 2 * 2 * width  # two FMA pipes, 2 flops per FMA lane
    cores = os.cpu_count() or 1
    return {
        "cores": cores,
        "clock_ghz": None if mhz is None else mhz / 1e3,
        "flops_per_cycle": per_cycle,
        "peak_gflops": None if mhz is None else cores * mhz / 1e3 * per_cycle,
    }


def _flops() -> dict[str, int]:
    from trirotor.simulation.fast import compile_model

    plant, _, _ = measure.scenario("h2-spiral")
    return compile_model(plant).flops


def run_benchmarks(*, quick: bool = False, cache: Path | None = None) -> dict[str, Any]:
    """Every case of the module doc, with ratios against the baselines measured in this run."""
    import tempfile

    budget = Budget(quick)
    results: dict[str, Any] = {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "python": platform.python_version(),
            **peak_flops(),
        },
        "budget": "quick" if quick else "full",
        "closed_loop": {},
    }
    with tempfile.TemporaryDirectory() as tmp:
        results["compile"] = compile_times(cache or Path(tmp) / "kernels")
    for name in measure.CLOSED_LOOP_SCENARIOS:
        fast = fast_closed_loop(name, budget)
        numpy_rk4 = measure.measure_numpy_rk4(name, duration=budget.duration, dt=budget.dt)
        ivp = {
            method: measure.measure_solve_ivp(
                name, duration=budget.duration, method=method, target_error=fast["errors"]["error"]
            )
            for method in SOLVE_IVP_METHODS
        }
        jax_rk4 = measure.measure_reference_rk4(name, duration=budget.duration, dt=budget.dt)
        adaptive = fast_adaptive(name, budget, fast["errors"]["error"])
        results["closed_loop"][name] = {
            "fast": fast,
            "fast_adaptive": adaptive,
            "numpy_rk4": numpy_rk4,
            "solve_ivp": ivp,
            "jax_rk4": jax_rk4,
            "speedup_vs_solve_ivp": {
                method: None
                if r["chosen"] is None
                else r["chosen"]["wall_time"] / fast["wall_time"]
                for method, r in ivp.items()
            },
            "speedup_vs_numpy_rk4": numpy_rk4["wall_time"] / fast["wall_time"],
            "speedup_vs_jax_rk4": jax_rk4["wall_time"] / fast["wall_time"],
        }
    open_fast, open_bare = fast_open_loop(budget)
    results["open_loop"] = {
        "fast": open_fast, "bare_rk4": open_bare, "mujoco": mujoco_open_loop(budget)
    }  # fmt: skip
    results["open_loop"]["speedup_vs_mujoco"] = (
        results["open_loop"]["mujoco"]["time_per_step"]
        / results["open_loop"]["fast"]["time_per_step"]
    )
    results["batch"] = fast_batch(budget)
    results["sweep"] = sweep_throughput(budget)
    flops = _flops()
    per_step = 4 * flops["rhs"]
    achieved = per_step / results["open_loop"]["fast"]["time_per_step"]
    batch_rate = results["batch"]["state_steps_per_second"]
    peak = results["machine"]["peak_gflops"]
    results["flops"] = {
        "generated": flops,
        "open_loop_gflops": achieved / 1e9,
        "batch_gflops_lower_bound": 4 * (flops["rhs"] + flops["position_terms"]) * batch_rate / 1e9,
        "fraction_of_peak_open_loop": None if not peak else achieved / 1e9 / peak,
    }
    return results
