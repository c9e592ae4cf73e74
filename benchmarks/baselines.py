"""Run the benchmark baselines (issue #7) and print a table; optionally save the dicts as JSON.

    python benchmarks/baselines.py                      # 100 s closed loops, 1 s open loop
    python benchmarks/baselines.py --duration 10 --no-jax --json baselines.json

Closed loop (``h2-spiral``: output zeroing on ``stable``; ``relaxed-hover-move``: relaxed-hover
LQR on ``paper``): the numpy RK4 loop at fixed step dt, scipy's solve_ivp at the loosest
tolerance that reaches the RK4 loop's error ("equal accuracy"; both step onto the reference's
switch from the left, as the project's simulators do), and, for context, the project's
JAX reference simulator at the same fixed step. Open loop (``paper`` spinning hover, perturbed):
MuJoCo RK4 with thrust and drag held over each step, and the numpy RK4 loop. Errors are against
the reference simulator with dopri8 at rtol = atol = 1e-12 (see benchmarks.measure).
Wall-clock figures depend on the machine and its load; run it on an idle one.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path
from typing import Any

if not __package__:  # run as a script: make the checkout's `benchmarks` package importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks import measure
from benchmarks.open_loop import measure_mujoco


def _row(case: str, name: str, work: str, per: float | None, total: float | None, errors: dict):
    per_text = f"{per * 1e6:10.2f}" if per is not None else " " * 10
    total_text = f"{total:9.3f}" if total is not None else " " * 9
    return (
        f"{case:<22} {name:<36} {work:>16} {per_text} {total_text} "
        f"{errors['error']:10.2e} {errors['position']:10.2e}"
    )


HEADER = (
    f"{'case':<22} {'baseline':<36} {'steps / evals':>16} {'us/step':>10} {'total s':>9} "
    f"{'error':>10} {'pos err m':>10}"
)


def closed_loop(args: argparse.Namespace, results: list[dict[str, Any]]) -> list[str]:
    lines = []
    for name in args.scenarios:
        case = f"{name} {args.duration:g} s"
        rk = measure.measure_numpy_rk4(name, duration=args.duration, dt=args.dt)
        results.append(rk)
        lines.append(
            _row(case, f"numpy RK4 loop, dt {args.dt:g}", f"{rk['steps']} steps",
                 rk["time_per_step"], rk["wall_time"], rk["errors"])
        )  # fmt: skip
        target = rk["errors"]["error"]
        for method in args.methods:
            ivp = measure.measure_solve_ivp(
                name, duration=args.duration, method=method, target_error=target
            )
            results.append(ivp)
            chosen = ivp["chosen"]
            if chosen is None:
                lines.append(f"{case:<22} solve_ivp {method}: no tolerance reached {target:.2e}")
                continue
            lines.append(
                _row(case, f"solve_ivp {method}, rtol {chosen['rtol']:g}",
                     f"{chosen['nfev']} evals", None, chosen["wall_time"], chosen["errors"])
            )  # fmt: skip
        if args.jax:
            ref = measure.measure_reference_rk4(name, duration=args.duration, dt=args.dt)
            results.append(ref)
            lines.append(
                _row(case, f"JAX simulate rk4, dt {args.dt:g} (ctx)", f"{ref['steps']} steps",
                     ref["time_per_step"], ref["wall_time"], ref["errors"])
            )  # fmt: skip
    return lines


def open_loop(args: argparse.Namespace, results: list[dict[str, Any]]) -> list[str]:
    lines = []
    case = "paper hover, open 1 s"
    for forces in ("step", "stage"):
        mj = measure_mujoco(dt=args.mujoco_dt, forces=forces)
        results.append(mj)
        label = "held forces" if forces == "step" else "forces per stage"
        lines.append(
            _row(case, f"MuJoCo RK4 {label}, dt {args.mujoco_dt:g}", f"{mj['steps']} steps",
                 mj["time_per_step"], mj["wall_time"], mj["errors"])
        )  # fmt: skip
        lines.append(
            _row(case, f"  same, dt {args.mujoco_dt / 2:g}", "", None, None,
                 mj["errors_half_step"])
        )  # fmt: skip
        if forces == "step":
            lines.append(
                f"{case:<22} {'  bare mj_step (no Python forces)':<36} {'':>16} "
                f"{mj['bare_mj_step_time'] * 1e6:10.2f}"
            )
            np_rk4 = mj["numpy_rk4"]
            lines.append(
                _row(case, f"numpy RK4 loop, dt {args.mujoco_dt:g}", f"{mj['steps']} steps",
                     np_rk4["time_per_step"], np_rk4["wall_time"], np_rk4["errors"])
            )  # fmt: skip
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=100.0, help="closed-loop length (s)")
    parser.add_argument("--dt", type=float, default=1e-3, help="RK4 step, closed loop (s)")
    parser.add_argument("--mujoco-dt", type=float, default=1e-3, help="MuJoCo timestep (s)")
    parser.add_argument(
        "--scenarios", nargs="*", default=list(measure.CLOSED_LOOP_SCENARIOS), help="closed loop"
    )
    parser.add_argument("--methods", nargs="*", default=["DOP853"], help="solve_ivp methods")
    parser.add_argument("--no-jax", dest="jax", action="store_false", help="skip the JAX rows")
    parser.add_argument("--no-mujoco", dest="mujoco", action="store_false")
    parser.add_argument(
        "--check-reference", action="store_true", help="error of the rtol 1e-12 reference itself"
    )
    parser.add_argument("--json", help="write every measurement dict to this file")
    args = parser.parse_args(argv)

    results: list[dict[str, Any]] = []
    lines = closed_loop(args, results)
    if args.mujoco:
        lines += open_loop(args, results)
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(HEADER)
    print("-" * len(HEADER))
    print("\n".join(lines))
    print(
        "error: max over the saved times of the position (m), velocity (m/s), attitude (rad) and "
        "body-rate (rad/s) errors and the rotor-speed error / largest rotor speed"
    )
    if args.check_reference:
        for name in args.scenarios:
            _, tight = measure.reference_trajectory(name, args.duration, 1001, 1e-14, 1e-14)
            _, x_ref = measure.reference_trajectory(name, args.duration)
            err = measure.state_errors(x_ref, tight)
            results.append({"reference_check": name, "errors": err})
            print(f"reference {name}: rtol 1e-12 vs 1e-14, error {err['error']:.2e}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(results, fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
