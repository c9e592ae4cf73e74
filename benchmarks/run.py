"""The project's benchmark (issue #7): fast path vs numpy + solve_ivp, MuJoCo and JAX.

    python benchmarks/run.py [OUT_DIR] [--quick]      (same as `trirotor bench --out OUT_DIR`)

Prints the table and writes bench.md and bench.json. Run it on an idle machine.
"""

from __future__ import annotations

import sys
from pathlib import Path

from trirotor.benchmark.suite import run_benchmarks, to_markdown, write_results

if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--quick"]
    results = run_benchmarks(quick="--quick" in sys.argv)
    print(to_markdown(results))
    for path in write_results(results, Path(args[0] if args else ".")):
        print(path)
