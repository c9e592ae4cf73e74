"""Cost per RK4 step on the fast path: a user's output against the paper's position output.

Output zeroing of examples/custom_output.py's output (altitude, roll and pitch; relative degree
(3, 2, 2)) and of the position output h = xi - r (3, 3, 3), both on the stable trirotor from its
spinning hover, 100 s at dt = 1 ms, best of five runs each, in this process.

Run: ``python benchmarks/output_cost.py``
"""

from __future__ import annotations

import runpy
import time
from pathlib import Path

import trirotor as tr

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "custom_output.py"


def measure(repeats: int = 5, duration: float = 100.0) -> dict[str, float]:
    example = runpy.run_path(str(EXAMPLE))
    model, custom, x0 = example["design"]()
    position = tr.output_zeroing(model, tr.PositionOutput(tr.SetPoint([0.0, 0.0, 0.5])), x0)
    laws = {"custom output (3, 2, 2)": custom, "position output (3, 3, 3)": position}
    steps = round(duration / 1e-3)
    best = {}
    for law in laws.values():  # compile (or load) first
        tr.simulate(model, law, x0, (0.0, 0.01), solver="rk4", dt=1e-3, backend="numba")
    for _ in range(repeats):
        for name, law in laws.items():
            start = time.perf_counter()
            tr.simulate(
                model, law, x0, (0.0, duration), solver="rk4", dt=1e-3, backend="numba", saveat=2
            )
            elapsed = time.perf_counter() - start
            best[name] = min(best.get(name, float("inf")), elapsed / steps * 1e6)
    return best


def main() -> None:
    best = measure()
    for name, us in best.items():
        print(f"{name}: {us:.3f} us per RK4 step")
    custom, position = best.values()
    print(f"ratio custom / position: {custom / position:.2f}")


if __name__ == "__main__":
    main()
