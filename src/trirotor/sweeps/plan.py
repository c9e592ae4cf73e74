"""A spec checked against its scenario and airframe and expanded: the axes' values, the run
grid's dimensions (parameter axes first, then initial-state axes, each in spec order) and its
chunks. Every error is raised here, before any work."""

from __future__ import annotations

import copy
import hashlib
import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from trirotor.model.airframe import Airframe, AirframeError, resolve_airframe
from trirotor.scenarios import Scenario, ScenarioError, load_scenario
from trirotor.sweeps.fields import Field, SweepError, get_number, parse_field, set_airframe
from trirotor.sweeps.spec import METRICS, Grid, Random, SweepSpec, Values

__all__ = ["Dimension", "Plan", "make_plan"]

_RESERVED = {*METRICS, "t_end", "trajectory", "time", "state"}


@dataclass(frozen=True)
class Dimension:
    """One axis of the run grid: ``values[i, k]`` is field k at index i; ``sampled``: drawn at
    random (its coordinate is the sample number, the fields' values are coordinates beside)."""

    name: str
    fields: tuple[Field, ...]
    values: np.ndarray
    sampled: bool

    @property
    def size(self) -> int:
        return len(self.values)

    @property
    def is_state(self) -> bool:
        return self.fields[0].is_state


@dataclass(frozen=True)
class Plan:
    """What a sweep runs: the base scenario (overrides applied), its airframe's dict, the grid's
    dimensions and chunk shape; ``token`` identifies it (the spec and scenario texts)."""

    spec: SweepSpec
    scenario: Scenario
    airframe: dict[str, Any]
    dims: tuple[Dimension, ...]
    chunk_shape: tuple[int, ...]
    token: str

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(d.size for d in self.dims)

    @property
    def runs(self) -> int:
        return int(np.prod(self.shape))

    @property
    def parameter_dims(self) -> tuple[Dimension, ...]:
        return tuple(d for d in self.dims if not d.is_state)

    @property
    def grid(self) -> tuple[int, ...]:
        """Chunks along each dimension."""
        return tuple(-(-s // c) for s, c in zip(self.shape, self.chunk_shape, strict=True))

    def chunks(self) -> list[tuple[int, ...]]:
        """Every chunk's index in the chunk grid, in C order."""
        return list(itertools.product(*(range(n) for n in self.grid)))

    def region(self, chunk: tuple[int, ...]) -> tuple[slice, ...]:
        """The runs of ``chunk``: a slice along each dimension."""
        return tuple(
            slice(i * c, min((i + 1) * c, s))
            for i, c, s in zip(chunk, self.chunk_shape, self.shape, strict=True)
        )

    def point(self, index: tuple[int, ...]) -> tuple[Scenario, Airframe | None]:
        """The scenario and airframe (None: the scenario's own) at a parameter point: one index
        per parameter dimension."""
        scenario_values: dict[str, Any] = {}
        airframe = None
        for dim, i in zip(self.parameter_dims, index, strict=True):
            for f, v in zip(dim.fields, dim.values[i], strict=True):
                if f.namespace == "scenario":
                    scenario_values[".".join(map(str, f.steps))] = float(v)
                else:
                    airframe = airframe or copy.deepcopy(self.airframe)
                    set_airframe(airframe, f.steps, float(v))
        scenario = (
            self.scenario.with_overrides(scenario_values) if scenario_values else self.scenario
        )
        return scenario, None if airframe is None else Airframe.from_dict(airframe)


def _nominal(f: Field, airframe: dict[str, Any], scenario: dict[str, Any]) -> float | None:
    if f.namespace == "state":
        return None
    return get_number(airframe if f.namespace == "airframe" else scenario, f.steps)


def _dimension(i: int, axis: Grid | Values | Random, scenario: Scenario, af: dict) -> Dimension:
    where = f"axes[{i}]"
    try:
        fields = tuple(parse_field(p, af, scenario.data) for p in axis.fields)
    except SweepError as exc:
        raise SweepError(f"{where}.field: {exc}") from None
    if len({f.is_state for f in fields}) > 1:
        raise SweepError(f"{where}.fields: mixes state. fields with parameters")
    if isinstance(axis, Grid):
        values = np.linspace(axis.start, axis.stop, axis.num)[:, None]
    elif isinstance(axis, Values):
        values = np.asarray(axis.values, dtype=float)[:, None]
    else:
        rng = np.random.default_rng(axis.seed)
        if axis.relative is not None:
            nominal = []
            for f in fields:
                n = _nominal(f, af, scenario.data)
                if n is None:
                    raise SweepError(
                        f"{where}: {f.path} has no nominal value in the base scenario; "
                        "give low and high instead of relative"
                    )
                nominal.append(float(n))
            u = rng.uniform(-axis.relative, axis.relative, size=(axis.samples, len(fields)))
            values = np.asarray(nominal) * (1.0 + u)
        else:
            values = rng.uniform(axis.low, axis.high, size=(axis.samples, len(fields)))
    name = axis.name or [s for s in fields[0].steps if isinstance(s, str) and s != "*"][-1]
    if not name.isidentifier():
        raise SweepError(f"{where}.name: give the axis a name (an identifier), got {name!r}")
    if name in _RESERVED:
        raise SweepError(f"{where}.name: {name!r} is a result variable; choose another name")
    return Dimension(name, fields, values, isinstance(axis, Random))


def _chunk_shape(shape: tuple[int, ...], runs: int) -> tuple[int, ...]:
    """Runs per chunk filled from the last dimension: whole trailing dimensions, then part of
    one, then 1."""
    out = [1] * len(shape)
    left = runs
    for d in reversed(range(len(shape))):
        out[d] = max(1, min(shape[d], left))
        if out[d] < shape[d]:
            break
        left //= shape[d]
    return tuple(out)


def make_plan(spec: SweepSpec) -> Plan:
    """Check ``spec`` against its scenario and airframe and expand it.

    Raises:
        SweepError: naming the field at fault (scenario, override, axis or parameter point).
    """
    try:
        scenario = load_scenario(spec.scenario)
        if spec.overrides:
            scenario = scenario.with_overrides(dict(spec.overrides))
        af = resolve_airframe(scenario.data["airframe"]).to_dict()
    except (ScenarioError, AirframeError) as exc:
        raise SweepError(f"scenario: {exc}") from None
    saveat = scenario.data.get("saveat", 1001)
    samples = spec.metrics.trajectory_samples
    if samples and (saveat - 1) % (samples - 1):
        raise SweepError(
            f"metrics.trajectory_samples: {samples} samples do not divide the scenario's "
            f"{saveat} saved times evenly; (saveat - 1) / (samples - 1) must be an integer"
        )
    dims = [_dimension(i, a, scenario, af) for i, a in enumerate(spec.axes)]
    names = [d.name for d in dims]
    for i, n in enumerate(names):
        if names.index(n) != i:
            raise SweepError(f"axes[{i}].name: {n!r} is also axes[{names.index(n)}]'s name")
    paths = [f.path for d in dims for f in d.fields]
    for p in paths:
        if paths.count(p) > 1:
            raise SweepError(f"axes: {p} is varied by more than one axis")
    ordered = tuple(d for d in dims if not d.is_state) + tuple(d for d in dims if d.is_state)
    shape = tuple(d.size for d in ordered)
    token = hashlib.sha256((spec.to_toml() + repr(sorted(scenario.data.items()))).encode())
    plan = Plan(
        spec,
        scenario,
        af,
        ordered,
        _chunk_shape(shape, spec.runs_per_chunk),
        token.hexdigest()[:16],
    )
    for index in itertools.product(*(range(d.size) for d in plan.parameter_dims)):
        try:
            plan.point(index)
        except (ScenarioError, AirframeError) as exc:
            where = ", ".join(
                f"{d.name}[{i}]" for d, i in zip(plan.parameter_dims, index, strict=True)
            )
            raise SweepError(f"axes: the parameter point {where}: {exc}") from None
    return plan
