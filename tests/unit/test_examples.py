"""Every example's main() runs."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import matplotlib.image

ROOT = Path(__file__).resolve().parents[2]


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_paper_figures_example(tmp_path):
    written = load("paper_figures").main(tmp_path, duration=2.0)
    assert [p.name for p in written] == [
        "fig3_spiral_3d.png",
        "fig4_spiral.png",
        "fig4_relaxed_hover_move.png",
    ]
    for p in written:
        assert matplotlib.image.imread(p).shape[2] in (3, 4)
