"""The architecture is enforced: import-linter's contracts (pyproject.toml) and no import cycles."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import grimp

ROOT = Path(__file__).resolve().parents[2]

# Cycles known today, each to be broken and then removed from here (the test fails both on a new
# cycle and on a listed one that is gone). None: both backends import the shared seam
# (simulation/runs.py) and the front door (simulation/api.py) imports both.
KNOWN_CYCLES: list[list[str]] = []


def _python(code: str, check: bool = False) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in a fresh interpreter that imports this checkout's src/ first, whatever is
    installed (an editable install may point at another checkout)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=check,
    )


def test_import_contracts_are_kept():
    """`lint-imports` with the contracts of pyproject.toml: layers and forbidden imports."""
    run = _python(
        "import sys, importlinter.cli as c; sys.exit(c.lint_imports(no_cache=True, no_logo=True))"
    )
    assert run.returncode == 0, f"import contracts broken:\n{run.stdout}\n{run.stderr}"
    assert "0 broken" in run.stdout


def import_cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    modules = sorted(graph.modules)
    edges = {m: sorted(graph.find_modules_directly_imported_by(m) & graph.modules) for m in modules}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    for start in modules:
        if start in index:
            continue
        work = [(start, iter(edges[start]))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, successors = work[-1]
            for nxt in successors:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(edges[nxt])))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        components.append(sorted(component))
    return components


def test_import_cycle_detector_finds_a_cycle():
    graph = grimp.ImportGraph()
    for a, b in [("p.a", "p.b"), ("p.b", "p.c"), ("p.c", "p.a"), ("p.c", "p.d")]:
        graph.add_import(importer=a, imported=b)
    assert import_cycles(graph) == [["p.a", "p.b", "p.c"]]


def test_no_import_cycles_between_modules():
    """No module of src/ imports itself through others (function-level imports included)."""
    run = _python(
        "import grimp; g = grimp.build_graph('trirotor', cache_dir=None); "
        "print('\\n'.join(f'{a} {b}' for a in sorted(g.modules) "
        "for b in sorted(g.find_modules_directly_imported_by(a))))",
        check=True,
    )
    graph = grimp.ImportGraph()
    for line in run.stdout.splitlines():
        importer, imported = line.split()
        graph.add_import(importer=importer, imported=imported)
    cycles = import_cycles(graph)
    details = []
    for component in cycles:
        members = set(component)
        details.append(
            " <-> ".join(component)
            + ": "
            + ", ".join(
                f"{a} -> {b}"
                for a in component
                for b in sorted(graph.find_modules_directly_imported_by(a) & members)
            )
        )
    assert cycles == KNOWN_CYCLES, (
        "import cycles (KNOWN_CYCLES lists the ones to break):\n" + "\n".join(details)
    )
