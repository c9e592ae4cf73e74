"""Wall times of the main jobs in fresh processes, cold and warm (issue: the main job in a minute).

Each job runs as a user runs it, ``python -m trirotor ...`` in a new process. "cold" starts with
empty kernel and JAX caches (fresh ``$TRIROTOR_CACHE_DIR`` and ``$TRIROTOR_JAX_CACHE_DIR``),
"warm" is the same command again with the caches the cold run filled. The targets are the
issue's: reproduce 60 s, reproduce --quick 20 s, analyze 5 s cold, and half of that warm.

Run: ``python benchmarks/wall_times.py [--skip-full]``
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

JOBS = {
    "trirotor analyze paper": (["analyze", "paper"], 5.0),
    "trirotor reproduce --quick": (["reproduce", "--quick", "--out", "{out}"], 20.0),
    "trirotor reproduce": (["reproduce", "--out", "{out}"], 60.0),
}


def _run(args: list[str], caches: Path) -> float:
    env = {
        **os.environ,
        "TRIROTOR_CACHE_DIR": str(caches / "kernels"),
        "TRIROTOR_JAX_CACHE_DIR": str(caches / "jax"),
    }
    args = [a.replace("{out}", str(caches / "report")) for a in args]
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "trirotor", *args], env=env, check=True, stdout=subprocess.DEVNULL
    )
    return time.perf_counter() - start


def measure(skip_full: bool = False) -> dict[str, tuple[float, float, float]]:
    """{job: (cold s, warm s, target s)}."""
    out = {}
    for name, (args, target) in JOBS.items():
        if skip_full and name == "trirotor reproduce":
            continue
        with tempfile.TemporaryDirectory(prefix="trirotor-wall-") as folder:
            cold = _run(args, Path(folder))
            warm = _run(args, Path(folder))
        out[name] = (cold, warm, target)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-full", action="store_true", help="leave out the full reproduce")
    figures = measure(parser.parse_args().skip_full)
    print(f"{'job':<28} {'cold (s)':>9} {'warm (s)':>9} {'target cold/warm (s)':>21}")
    for name, (cold, warm, target) in figures.items():
        print(f"{name:<28} {cold:9.1f} {warm:9.1f} {target:>13.0f} / {target / 2:<5.1f}")


if __name__ == "__main__":
    main()
