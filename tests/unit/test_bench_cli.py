"""`trirotor bench` and the benchmark scripts: they find the checkout's benchmarks/ folder, and
say what to do without one. Nothing here runs the benchmark itself (it takes minutes); the same
in fresh processes is tests/integration/test_bench_scripts.py."""

from __future__ import annotations

import ast
from pathlib import Path

from typer.testing import CliRunner

import trirotor
from trirotor.cli import CHECKOUT_ENV, NO_CHECKOUT, app, find_checkout

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = Path(trirotor.__file__).resolve().parent


def test_bench_without_a_checkout_prints_one_line_and_exits_2(tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app, ["bench", "--quick", "--out", str(out)], env={CHECKOUT_ENV: str(tmp_path)}
    )
    assert result.exit_code == 2
    assert isinstance(result.exception, SystemExit)  # typer.Exit, not an error
    assert result.stderr.splitlines() == [NO_CHECKOUT]
    assert "clone" in NO_CHECKOUT and CHECKOUT_ENV in NO_CHECKOUT
    assert result.stdout == ""
    assert not out.exists()


def test_find_checkout(tmp_path, monkeypatch):
    assert find_checkout([ROOT / "tests" / "unit"]) == ROOT
    assert find_checkout([ROOT]) == ROOT
    assert find_checkout([tmp_path]) is None
    assert find_checkout([tmp_path, ROOT / "benchmarks"]) == ROOT
    (tmp_path / "benchmarks").mkdir()
    (tmp_path / "benchmarks" / "run.py").write_text("")
    assert find_checkout([tmp_path / "benchmarks"]) is None  # not a package: no __init__.py
    # The environment variable names the only folder tried, even inside a checkout.
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv(CHECKOUT_ENV, str(tmp_path))
    assert find_checkout() is None
    monkeypatch.setenv(CHECKOUT_ENV, str(ROOT))
    assert find_checkout() == ROOT


def test_the_package_never_imports_the_benchmarks_at_import_time():
    """The wheel has no benchmarks/: no module of trirotor may import it at module level."""
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        nodes = [n for n in ast.walk(tree) if isinstance(n, ast.Import | ast.ImportFrom)]
        top = [n for n in nodes if not _inside_function(tree, n)]
        for node in top:
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module]
            if any(name and name.split(".")[0] == "benchmarks" for name in names):
                offenders.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    assert offenders == []


def _inside_function(tree: ast.Module, target: ast.AST) -> bool:
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and any(
            child is target for child in ast.walk(node)
        ):
            return True
    return False
