"""The README's quickstart runs as written (it simulates, so it is not in tests/unit)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_readme_quickstart_runs(tmp_path, monkeypatch):
    block = re.search(
        r"## Quickstart\n\n```python\n(.+?)\n```", (ROOT / "README.md").read_text(), re.S
    )
    assert block is not None
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(block.group(1), "README quickstart", "exec"), namespace)
    assert namespace["x_dot"].shape == (16,)
    assert (tmp_path / "paper.toml").exists() and (tmp_path / "h1.nc").exists()
    assert namespace["run"].status == "completed"
