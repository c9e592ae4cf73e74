"""The bad-input catalogue's bookkeeping: one case per row, an id ``area/name``, counted per area
for the README's "How bad input is handled" table (tests/unit/test_readme.py)."""

from __future__ import annotations

import collections
from collections.abc import Iterable
from types import ModuleType

import pytest
from _pytest.mark.structures import ParameterSet

AREAS = {
    "airframes": "airframe parameters: ranges, shapes, rigid-body inertia, degenerate layouts",
    "toml": "airframe and scenario files: binary, folder, missing, not TOML, bad keys",
    "states": "initial states: shape, finiteness, zero-norm quaternion, Euler gimbal lock",
    "solver": "solver settings: rtol, atol, dt, max_steps, t_span, saveat, cost estimate",
    "controllers": "controller gains, limits and references",
    "faults": "plant faults in runs: rotor numbers, loss factors, fault times",
    "scenarios": "scenario values and `--set` overrides",
    "analyses": "degenerate or extreme airframes: 'no equilibrium exists' only when proven",
    "results": "trajectory files: foreign NetCDF, wrong shapes, not NetCDF; Trajectory arrays",
    "cli": "every subcommand and option: one line, exit code 2, no traceback",
    "statuses": "non-finite torque or state: status non_finite, the time and the quantity",
    "signals": "SIGINT, SIGTERM while compiling, integrating, reproducing: exit < 1 s, no leftover",
}
"""The areas, in the README's order, with what their cases cover."""


def case(area: str, name: str, *values: object, marks: Iterable = ()) -> object:
    """One catalogue row: ``pytest.param(*values, id="area/name")``."""
    if area not in AREAS:
        raise ValueError(f"area: must be one of {list(AREAS)}, got {area!r}")
    return pytest.param(*values, id=f"{area}/{name}", marks=tuple(marks))


def tables(module: ModuleType) -> list[list[object]]:
    """The module's catalogue tables: its module-level lists of rows made by :func:`case`."""
    return [
        v for v in vars(module).values()
        if isinstance(v, list) and v and all(isinstance(p, ParameterSet) for p in v)
        and all("/" in (p.id or "") for p in v)
    ]  # fmt: skip


def counts(tables: Iterable[Iterable[object]]) -> dict[str, int]:
    """Cases per area over the given parameter tables."""
    found = collections.Counter(p.id.split("/", 1)[0] for table in tables for p in table)
    return {area: found[area] for area in AREAS}


def readme_table(per_area: dict[str, int]) -> str:
    """The README table: area, what is covered, number of cases."""
    lines = ["| area | what is covered | cases |", "|---|---|---|"]
    lines += [f"| {a} | {AREAS[a]} | {n} |" for a, n in per_area.items()]
    lines.append(f"| **all** | | **{sum(per_area.values())}** |")
    return "\n".join(lines)
