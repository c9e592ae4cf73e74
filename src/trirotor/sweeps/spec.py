"""The sweep specification: a base scenario, axes and the metrics kept per run, as TOML or as
these dataclasses (:func:`spec_from_toml` and :meth:`SweepSpec.to_toml` convert exactly).

A spec file::

    name = "basin"
    scenario = "relaxed-hover"      # a shipped scenario or a TOML file (relative to this file)
    runs_per_chunk = 16             # runs per Dask task and per Zarr chunk

    [overrides]                     # scenario keys, as `trirotor simulate --set`
    duration = 2.0

    [[axes]]                        # a grid: start, stop, num
    field = "state.roll_deg"
    start = -30.0
    stop = 30.0
    num = 4

    [[axes]]                        # a list of values
    field = "airframe.rotors[*].drag"
    values = [1.8e-6, 3.6e-6]

    [[axes]]                        # random samples: +-20 % uniform, or low/high
    name = "inertia_error"
    fields = ["airframe.inertia[0][0]", "airframe.inertia[1][1]", "airframe.inertia[2][2]"]
    samples = 8
    seed = 1
    relative = 0.2

    [metrics]
    keep = ["status", "final_tilt_deg"]   # default: all of METRICS
    trajectory_samples = 11               # a decimated state trajectory per run (0: none)

Field paths are described in :mod:`trirotor.sweeps.fields`.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from trirotor.sweeps.fields import SweepError

__all__ = [
    "METRICS",
    "Axis",
    "Grid",
    "Metrics",
    "Random",
    "SweepSpec",
    "Values",
    "load_spec",
    "spec_from_toml",
]

METRICS = (
    "status", "final_position_error", "initial_tilt_deg", "final_tilt_deg", "max_tilt_deg",
    "rotor_speed_margin", "settling_time", "outcome",
)  # fmt: skip
"""Per-run outcomes a sweep can keep (:mod:`trirotor.sweeps.metrics` defines each)."""


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SweepError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _count(value: Any, where: str, *, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SweepError(f"{where}: expected an integer, got {value!r}")
    if value < least:
        raise SweepError(f"{where}: must be >= {least}, got {value}")
    return value


@dataclass(frozen=True)
class Grid:
    """``num`` equally spaced values of one field from ``start`` to ``stop`` (inclusive)."""

    field: str
    start: float
    stop: float
    num: int
    name: str | None = None

    @property
    def fields(self) -> tuple[str, ...]:
        return (self.field,)

    def check(self, where: str) -> None:
        _number(self.start, f"{where}.start")
        _number(self.stop, f"{where}.stop")
        _count(self.num, f"{where}.num", least=1)
        if self.num == 1 and self.start != self.stop:
            raise SweepError(f"{where}: num = 1 needs start == stop, got {self.start}, {self.stop}")


@dataclass(frozen=True)
class Values:
    """The listed values of one field."""

    field: str
    values: tuple[float, ...]
    name: str | None = None

    @property
    def fields(self) -> tuple[str, ...]:
        return (self.field,)

    def check(self, where: str) -> None:
        if not self.values:
            raise SweepError(f"{where}.values: an axis needs at least one value, got []")
        for i, v in enumerate(self.values):
            _number(v, f"{where}.values[{i}]")


@dataclass(frozen=True)
class Random:
    """``samples`` random draws of several fields jointly (one sweep dimension), seeded: each
    field uniform on nominal * (1 +- ``relative``), or on [``low``, ``high``]."""

    fields: tuple[str, ...]
    samples: int
    seed: int
    relative: float | None = None
    low: float | None = None
    high: float | None = None
    name: str = "sample"

    def check(self, where: str) -> None:
        if not self.fields:
            raise SweepError(f"{where}.fields: a random axis needs at least one field, got []")
        _count(self.samples, f"{where}.samples", least=1)
        _count(self.seed, f"{where}.seed", least=0)
        if (self.relative is None) == (self.low is None and self.high is None):
            raise SweepError(f"{where}: give either relative or low and high")
        if self.relative is not None:
            r = _number(self.relative, f"{where}.relative")
            if not 0 < r < 1:
                raise SweepError(f"{where}.relative: must be in (0, 1), got {r}")
        else:
            if self.low is None or self.high is None:
                raise SweepError(f"{where}: give both low and high")
            if not _number(self.low, f"{where}.low") < _number(self.high, f"{where}.high"):
                raise SweepError(f"{where}: need low < high, got {self.low}, {self.high}")


Axis = Grid | Values | Random


@dataclass(frozen=True)
class Metrics:
    """What each run keeps: ``keep`` of :data:`METRICS`, the thresholds they use, and
    optionally a decimated trajectory of ``trajectory_samples`` states."""

    keep: tuple[str, ...] = METRICS
    upright_deg: float = 2.0
    """A completed run ending within this tilt of the hover attitude is upright."""
    settle_position: float = 0.05
    """Settling: the position error stays within this (m) ..."""
    settle_tilt_deg: float = 5.0
    """... and the tilt from the hover attitude within this (deg) until the end."""
    trajectory_samples: int = 0

    def check(self) -> None:
        unknown = [k for k in self.keep if k not in METRICS]
        if unknown:
            raise SweepError(
                f"metrics.keep: unknown metric(s) {unknown}; valid are {list(METRICS)}"
            )
        if not self.keep:
            raise SweepError(f"metrics.keep: keep at least one of {list(METRICS)}")
        for name in ("upright_deg", "settle_position", "settle_tilt_deg"):
            if not _number(getattr(self, name), f"metrics.{name}") > 0:
                raise SweepError(f"metrics.{name}: must be > 0, got {getattr(self, name)}")
        _count(self.trajectory_samples, "metrics.trajectory_samples", least=0)
        if self.trajectory_samples == 1:
            raise SweepError("metrics.trajectory_samples: 0 (none) or >= 2, got 1")


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: ``scenario`` (a shipped name or a TOML file) with ``overrides`` (dotted keys),
    the Cartesian product of ``axes``, ``runs_per_chunk`` runs per task and Zarr chunk."""

    scenario: str
    axes: tuple[Axis, ...]
    overrides: Mapping[str, Any] = field(default_factory=dict)
    metrics: Metrics = Metrics()
    runs_per_chunk: int = 64
    name: str = "sweep"

    def to_dict(self) -> dict[str, Any]:
        """The TOML tables (what :func:`spec_from_toml` reads)."""
        axes = []
        for axis in self.axes:
            table = {k: v for k, v in vars(axis).items() if v is not None}
            for k in ("values", "fields"):
                if k in table:
                    table[k] = list(table[k])
            axes.append(table)
        metrics = vars(self.metrics) | {"keep": list(self.metrics.keep)}
        return {
            "name": self.name, "scenario": self.scenario, "runs_per_chunk": self.runs_per_chunk,
            "overrides": dict(self.overrides), "axes": axes, "metrics": metrics,
        }  # fmt: skip

    def to_toml(self) -> str:
        """The spec as TOML; floats round-trip exactly."""
        return tomli_w.dumps(self.to_dict())


_AXIS_KEYS = {
    Grid: {"field", "start", "stop", "num", "name"},
    Values: {"field", "values", "name"},
    Random: {"fields", "samples", "seed", "relative", "low", "high", "name"},
}
_TOP_KEYS = {"name", "scenario", "runs_per_chunk", "overrides", "axes", "metrics"}


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            out |= _flatten(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = value
    return out


def _axis(table: Any, where: str) -> Axis:
    if not isinstance(table, Mapping):
        raise SweepError(f"{where}: expected a table ([[axes]])")
    kind = Random if "fields" in table else Values if "values" in table else Grid
    unknown = sorted(set(table) - _AXIS_KEYS[kind])
    if unknown:
        raise SweepError(
            f"{where}: unknown key(s) {unknown} for a {kind.__name__.lower()} axis; valid keys are "
            f"{sorted(_AXIS_KEYS[kind])} (grid: field, start, stop, num; list: field, values; "
            "random: fields, samples, seed, relative or low/high)"
        )
    required = {
        Grid: ("field", "start", "stop", "num"), Values: ("field",), Random: ("samples", "seed"),
    }[kind]  # fmt: skip
    missing = [k for k in required if k not in table]
    if missing:
        raise SweepError(f"{where}: missing key(s) {missing}")
    args = dict(table)
    for k in ("values", "fields"):
        if k in args:
            if not isinstance(args[k], list):
                raise SweepError(f"{where}.{k}: expected a list, got {args[k]!r}")
            args[k] = tuple(args[k])
    for k in ("field", "name"):
        if k in args and not isinstance(args[k], str):
            raise SweepError(f"{where}.{k}: expected a string, got {args[k]!r}")
    if kind is Random and not all(isinstance(f, str) for f in args["fields"]):
        raise SweepError(f"{where}.fields: expected a list of strings")
    axis = kind(**args)
    axis.check(where)
    return axis


def spec_from_dict(data: Mapping[str, Any], *, base: Path | None = None) -> SweepSpec:
    """A checked spec from TOML tables; a relative scenario path is taken from ``base``."""
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise SweepError(f"unknown key(s) {unknown}; valid top-level keys are {sorted(_TOP_KEYS)}")
    if "scenario" not in data or not isinstance(data["scenario"], str):
        raise SweepError("scenario: give a shipped scenario name or a scenario TOML file")
    scenario = data["scenario"]
    if base is not None and scenario.endswith(".toml") and not Path(scenario).is_absolute():
        scenario = str((base / scenario).resolve())
    axes_data = data.get("axes", [])
    if not isinstance(axes_data, list) or not axes_data:
        raise SweepError("axes: a sweep needs at least one axis ([[axes]])")
    axes = tuple(_axis(t, f"axes[{i}]") for i, t in enumerate(axes_data))
    overrides = data.get("overrides", {})
    if not isinstance(overrides, Mapping):
        raise SweepError("overrides: expected a table")
    metrics_data = dict(data.get("metrics", {}))
    known = set(Metrics.__dataclass_fields__)
    unknown = sorted(set(metrics_data) - known)
    if unknown:
        raise SweepError(f"metrics: unknown key(s) {unknown}; valid keys are {sorted(known)}")
    if "keep" in metrics_data:
        if not isinstance(metrics_data["keep"], list):
            raise SweepError(f"metrics.keep: expected a list, got {metrics_data['keep']!r}")
        metrics_data["keep"] = tuple(metrics_data["keep"])
    metrics = Metrics(**metrics_data)
    metrics.check()
    name = data.get("name", "sweep")
    if not isinstance(name, str) or not name:
        raise SweepError(f"name: expected a non-empty string, got {name!r}")
    runs = _count(data.get("runs_per_chunk", 64), "runs_per_chunk", least=1)
    return SweepSpec(scenario, axes, _flatten(overrides), metrics, runs, name)


def spec_from_toml(text: str, *, base: Path | None = None, source: str = "<string>") -> SweepSpec:
    """Parse and check a spec's TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{source}: not valid TOML: {exc}") from None
    return spec_from_dict(data, base=base)


def load_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Read a spec file; a scenario file it names is found beside it."""
    path = Path(path)
    if not path.is_file():
        raise SweepError(f"{path}: no such spec file")
    return spec_from_toml(path.read_text(encoding="utf-8"), base=path.parent, source=str(path))
