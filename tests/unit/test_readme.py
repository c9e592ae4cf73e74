"""The README's commands are the ones CI runs, and the test command does its own set-up."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def readme_commands() -> list[str]:
    return re.findall(r"```bash\n(.+?)\n```", (ROOT / "README.md").read_text(), flags=re.S)


def test_ci_runs_exactly_the_readme_test_command():
    run, test = readme_commands()[:2]
    assert "trirotor" in run and test == "bash tests/run"
    ci_lines = (ROOT / ".ci" / "run").read_text().splitlines()
    assert ci_lines[-1] == test


def test_the_test_script_installs_what_the_tests_need():
    """tests/run: the Debian packages when missing (apt-get update first), the venv, the test
    extras, ruff, and pytest with the script's arguments passed through."""
    script = (ROOT / "tests" / "run").read_text()
    steps = [
        "command -v chromium",
        "command -v chromedriver",
        "apt-get update",
        "apt-get install -y",
        "python3 -m venv .venv",
        ". .venv/bin/activate",
        'pip install -e ".[test]"',
        "ruff check .",
        'python -m pytest "$@"',
    ]
    positions = [script.find(step) for step in steps]
    assert -1 not in positions, [s for s, p in zip(steps, positions, strict=True) if p < 0]
    assert positions == sorted(positions)
    for package in ("python3-venv", "chromium", "chromium-driver"):
        assert f"missing+=({package})" in script
    subprocess.run(["bash", "-n", str(ROOT / "tests" / "run")], check=True)  # it parses


def test_bad_input_table_matches_the_catalogue():
    """The README's "How bad input is handled" table is the catalogue's count per area."""
    from tests import bad_input
    from tests.integration import test_bad_analysis, test_signals
    from tests.unit import test_bad_cli, test_bad_input

    modules = (test_bad_input, test_bad_cli, test_bad_analysis, test_signals)
    found = [t for m in modules for t in bad_input.tables(m)]
    ids = [p.id for t in found for p in t]
    assert len(ids) == len(set(ids)), "catalogue ids must be unique"
    table = bad_input.readme_table(bad_input.counts(found))
    assert table in (ROOT / "README.md").read_text(), (
        f"README table is stale; it should be:\n{table}"
    )


def test_every_test_the_docs_cite_exists():
    """Each ``tests/....py::name`` in the README and docs/ names a test function of that file
    (``name*``: at least one whose name starts so)."""
    missing = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for path, name, glob in re.findall(r"(tests/[\w/]+\.py)::\s*(\w+)(\*?)", doc.read_text()):
            file = ROOT / path
            pattern = rf"^def {name}\w*\(" if glob else rf"^def {name}\("
            if not (file.is_file() and re.search(pattern, file.read_text(), flags=re.M)):
                missing.append(f"{doc.name}: {path}::{name}{glob}")
    assert not missing, missing
