"""The project's benchmark (issue #7): fast path vs numpy + solve_ivp, MuJoCo and JAX.

    python benchmarks/run.py [OUT_DIR | --out OUT_DIR] [--quick]   (= `trirotor bench`)

Runs the suite once (:func:`benchmarks.suite.run_benchmarks`), writes bench.json and bench.md
(:func:`write_results`) and prints the table (:func:`to_markdown`). `trirotor bench` finds this
folder in the checkout and calls :func:`bench`. Run it on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

if not __package__:  # run as a script: make the checkout's `benchmarks` package importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.suite import run_benchmarks
from trirotor.files import write_text_atomic

__all__ = ["bench", "main", "to_markdown", "write_results"]


def bench(out: Path, *, quick: bool = False) -> tuple[dict[str, Any], list[Path]]:
    """Run every case once and write the results into ``out``: (results, written paths)."""
    results = run_benchmarks(quick=quick)
    return results, write_results(results, out)


def _ratio(ours: float, other: float) -> str:
    """``other`` against ``ours`` as the table's ratio column words it."""
    return f"{other / ours:.2f}x slower" if other >= ours else f"{ours / other:.2f}x faster"


def to_markdown(r: dict[str, Any]) -> str:
    """The benchmark table (the README quotes it)."""
    m = r["machine"]
    us = lambda s: f"{s * 1e6:.3g} us"  # noqa: E731
    lines = [
        f"Machine: {m['processor'] or m['platform']}, {m['cores']} cores"
        + (f", {m['clock_ghz']:.2f} GHz" if m["clock_ghz"] else "")
        + f", Python {m['python']}; budget: {r['budget']}.",
        "",
        "| case | implementation | time | per step | state error | ratio |",
        "|---|---|---|---|---|---|",
    ]
    for name, c in r["closed_loop"].items():
        f = c["fast"]
        case = f"{name}, {f['duration']:g} s closed loop"
        lines.append(
            f"| {case} | fast path (numba RK4, dt {f['dt']:g}) | {f['wall_time']:.3g} s | "
            f"{us(f['time_per_step'])} | {f['errors']['error']:.1e} | 1 |"
        )
        tsit5 = c["fast_adaptive"]["chosen"]
        if tsit5 is not None:
            lines.append(
                f"| {case} | fast path, adaptive (numba tsit5, rtol {tsit5['rtol']:g}) | "
                f"{tsit5['wall_time']:.3g} s | | {tsit5['errors']['error']:.1e} | "
                f"{f['wall_time'] / tsit5['wall_time']:.0f}x faster |"
            )
        for method, run in c["solve_ivp"].items():
            ivp = run["chosen"]
            if ivp is None:
                lines.append(
                    f"| {case} | numpy + solve_ivp {method}: no rtol down to "
                    f"{run['tries'][-1]['rtol']:g} reached the fast path's error | | | | |"
                )
                continue
            lines.append(
                f"| {case} | numpy + solve_ivp {method} (rtol {ivp['rtol']:g}, {ivp['nfev']} "
                f"evaluations) | {ivp['wall_time']:.3g} s | | {ivp['errors']['error']:.1e} | "
                f"{c['speedup_vs_solve_ivp'][method]:.0f}x slower |"
            )
        for key, label in (("numpy_rk4", "numpy RK4 loop"), ("jax_rk4", "JAX/diffrax RK4")):
            b = c[key]
            lines.append(
                f"| {case} | {label} | {b['wall_time']:.3g} s | {us(b['time_per_step'])} | "
                f"{b['errors']['error']:.1e} | {c['speedup_vs_' + key]:.0f}x slower |"
            )
    o = r["open_loop"]
    lines += [
        f"| open loop (zero torque) | fast path (numba RK4) | | {us(o['fast']['time_per_step'])} | "
        f"{o['fast']['errors']['error']:.1e} | 1 |",
        *(
            f"| open loop (zero torque) | bare RK4 loop (no events, no saving), {label} | | "
            f"{us(o['bare_rk4'][key])} | | "
            f"{_ratio(o['fast']['time_per_step'], o['bare_rk4'][key])} |"
            for key, label in (
                ("fast_rhs", "the fast path's generated rhs"),
                ("sympy_parametric", "sympy + CSE rhs, parameters read from a vector"),
                ("sympy_folded", "sympy + CSE rhs, this airframe's numbers folded in"),
            )
        ),
        f"| open loop (zero torque) | MuJoCo RK4 (forces per step; bare mj_step "
        f"{us(o['mujoco']['bare_mj_step'])}) | | {us(o['mujoco']['time_per_step'])} | "
        f"{o['mujoco']['errors']['error']:.1e} | {o['speedup_vs_mujoco']:.0f}x slower |",
    ]
    b, sw, c, fl = r["batch"], r["sweep"], r["compile"], r["flops"]
    rate = lambda d: f"{d['state_steps_per_second'] / 1e6:.2f} million state-steps/s"  # noqa: E731
    lines += [
        "",
        f"Batched closed loop (h2-spiral, {b['runs']} initial states x {b['steps_per_run']} RK4 "
        f"steps, {b['cores']} cores), the raw kernels: lanes (runs in lockstep) "
        f"{rate(b['lanes'])}, per-run batch {rate(b['per_run'])}: "
        f"{b['lanes_speedup']:.2f}x, results {'identical' if b['lanes_identical'] else 'DIFFERENT'}"
        f"; through simulate() (Trajectory objects included) {rate(b)} ({b['completed']} of "
        f"{b['runs']} completed).",
        f"Sweep of {sw['runs']} runs (roll x pitch, {sw['steps_per_run']} RK4 steps each) through "
        f"a {sw['workers']}-worker Dask LocalCluster, {sw['runs_per_chunk']} runs per chunk "
        f"({sw['chunks']} chunks): "
        f"{sw['wall_time']:.2f} s, {rate(sw)} = {sw['fraction_of_raw']:.0%} of the raw lanes "
        f"kernel on the same runs in this process ({sw['raw_lanes_wall_time']:.2f} s); "
        f"{sw['completed']} of {sw['runs']} completed; the first sweep of that shape on the "
        f"fresh workers (loading the kernels, JAX compiling): {sw['first_sweep_wall_time']:.2f} s.",
        f"Open loop: {us(o['fast']['time_per_step'])} per step = ({o['fast']['wall_time']:.4f} s "
        f"for {o['fast']['steps']} steps - {o['fast']['one_step_call'] * 1e3:.2f} ms for one "
        f"step, the call's overhead) / {o['fast']['steps'] - 1}.",
        f"Open loop against sympy + CSE (the same equations, written independently, compiled by "
        f"numba; bare RK4 loops of {o['bare_rk4']['steps']} steps, best of "
        f"{o['bare_rk4']['rounds']} rounds that alternate them with the fast path's runs, final "
        f"states within {o['bare_rk4']['max_difference']:.1e} of each other): the generated rhs "
        f"takes "
        f"{o['bare_rk4']['fast_rhs'] / o['bare_rk4']['sympy_parametric']:.2f}x the time of the "
        f"parametric one and {o['bare_rk4']['fast_rhs'] / o['bare_rk4']['sympy_folded']:.2f}x "
        f"that of the folded one; the fast path's step, events and saving included, "
        f"{o['fast']['time_per_step'] / o['bare_rk4']['sympy_parametric']:.2f}x the parametric "
        f"one's (target 1.3x, docs/fast.md) and "
        f"{o['fast']['time_per_step'] / o['bare_rk4']['sympy_folded']:.2f}x the folded one's.",
        f"Compile: first process {c['first_process']:.2f} s, second process (disk cache) "
        f"{c['second_process']:.2f} s.",
        f"Generated code: {fl['generated']['rhs']} flops per right-hand side, "
        f"{fl['generated']['position_terms']} for the output-zeroing terms; open loop achieves "
        f"{fl['open_loop_gflops']:.2f} GFLOP/s"
        + (
            f" = {fl['fraction_of_peak_open_loop']:.1%} of the estimated "
            f"{r['machine']['peak_gflops']:.0f} GFLOP/s peak."
            if fl["fraction_of_peak_open_loop"]
            else "."
        ),
    ]
    return "\n".join(lines) + "\n"


def write_results(results: dict[str, Any], out: Path) -> list[Path]:
    """bench.json and bench.md in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    return [
        write_text_atomic(out / "bench.json", json.dumps(results, indent=2, default=float) + "\n"),
        write_text_atomic(out / "bench.md", to_markdown(results)),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", nargs="?", type=Path, help="folder for bench.md, bench.json")
    parser.add_argument("--out", type=Path, help="the same, as `trirotor bench --out`")
    parser.add_argument("--quick", action="store_true", help="short runs: check the machinery")
    args = parser.parse_args(argv)
    if args.out and args.out_dir:
        parser.error("give the output folder once, as OUT_DIR or --out")
    results, paths = bench(args.out or args.out_dir or Path("."), quick=args.quick)
    print(to_markdown(results))
    for path in paths:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
