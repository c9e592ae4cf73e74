"""Wall time of the rotor-failure tables (`trirotor analyze PRESET --failures all`), one process.

Every failure set of ``failure_sets`` for each preset, analysed in turn as the CLI and the
reproduce report do; the first preset pays the shared compiles (the linearizations), each
preset its own search compiles (one residual + Jacobian and one screen per airframe).

``--max-size 1`` times the single failures only, the tables of ``trirotor reproduce --quick``
(``--max-size 3``, the default, those of the full run and of ``--failures all``).

Run: ``python benchmarks/failure_table.py [--presets paper quadrotor hexarotor] [--max-size 3]``
"""

from __future__ import annotations

import argparse
import time

from trirotor import EulerModel, preset
from trirotor.analysis.failure import analyze_failure, failure_sets


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["paper", "quadrotor", "hexarotor"])
    parser.add_argument("--max-size", type=int, default=3)
    args = parser.parse_args(argv)
    seconds: dict[str, float] = {}
    for name in args.presets:
        model = EulerModel(preset(name))
        start = time.perf_counter()
        sets = failure_sets(model.n_inputs, max_size=args.max_size)
        for failed in sets:
            analyze_failure(model, failed)
        seconds[name] = time.perf_counter() - start
        print(f"{name}: {len(sets)} failure sets in {seconds[name]:.1f} s", flush=True)
    print(f"all: {sum(seconds.values()):.1f} s")
    return seconds


if __name__ == "__main__":
    main()
