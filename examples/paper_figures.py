"""Regenerate the README figures: the paper's Fig. 3 and Fig. 4 (h2 spiral with the 50 s target
switch on the stable-zero-dynamics airframe) and Fig. 4 of the same move flown by the
relaxed-hover LQR on the default airframe.

    python examples/paper_figures.py [OUT_DIR]      (default: docs/figures)
"""

from __future__ import annotations

import sys
from pathlib import Path

from trirotor import plots
from trirotor.scenarios import load_scenario


def main(out: str | Path = "docs/figures", duration: float | None = None) -> list[Path]:
    """Simulate the two scenarios and write their figures; ``duration`` shortens the runs."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for scenario, figures in (
        (
            "h2-spiral",
            {"fig3_spiral_3d": plots.fig3_trajectory_3d, "fig4_spiral": plots.fig4_time_histories},
        ),
        ("relaxed-hover-move", {"fig4_relaxed_hover_move": plots.fig4_time_histories}),
    ):
        sc = load_scenario(scenario)
        if duration is not None:
            sc = sc.with_overrides({"duration": duration})
        traj = sc.run()
        for name, make in figures.items():
            path = out / f"{name}.png"
            make(traj).savefig(path, dpi=80)
            written.append(path)
    return written


if __name__ == "__main__":
    for p in main(*sys.argv[1:2]):
        print(p)
