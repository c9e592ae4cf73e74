"""Property-based fuzzing of the three inputs people write or hand over: airframe TOML files,
scenario ``--set`` values and NetCDF trajectory files. Whatever the input, the answer is a valid
object or the input's own error type (with a message naming a field), never another exception."""

from __future__ import annotations

import contextlib
import math

import numpy as np
import tomli_w
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.unit.test_plots import synthetic
from trirotor import Airframe, preset
from trirotor.cli.runs import _parse_override
from trirotor.model.airframe import AirframeError, airframe_from_toml
from trirotor.scenarios import _SCHEMA, Scenario, ScenarioError, load_scenario
from trirotor.trajectory import Trajectory, TrajectoryFileError

FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.sampled_from([0, -1, 1e-300, 1e300, math.nan, math.inf, -math.inf]),
)
leaves = st.one_of(numbers, st.booleans(), st.text(max_size=8))
values = st.recursive(
    leaves,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=10,
)


@st.composite
def mutated_airframes(draw) -> dict:
    data = preset("paper").to_dict()
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(["top", "rotor", "drop", "drop-rotor", "extra"]))
        if where == "top":
            data[draw(st.sampled_from(sorted(data)))] = draw(values)
        elif where == "rotor" and isinstance(data.get("rotors"), list) and data["rotors"]:
            rotor = draw(st.sampled_from(data["rotors"]))
            if isinstance(rotor, dict):
                rotor[draw(st.sampled_from(sorted(rotor) or ["drag"]))] = draw(values)
        elif where == "drop" and data:
            data.pop(draw(st.sampled_from(sorted(data))))
        elif where == "drop-rotor" and isinstance(data.get("rotors"), list) and data["rotors"]:
            data["rotors"].pop()
        else:
            data[draw(st.text(min_size=1, max_size=6))] = draw(values)
    return data


@FUZZ
@given(mutated_airframes())
def test_fuzzed_airframe_toml_is_an_airframe_or_an_airframe_error(data):
    try:
        text = tomli_w.dumps(data)
    except (TypeError, ValueError):  # not representable as TOML (e.g. a list of mixed tables)
        return
    try:
        af = airframe_from_toml(text)
    except AirframeError as exc:
        assert ":" in str(exc)  # names the field (or the source) first
    else:
        assert isinstance(af, Airframe) and af.n_rotors >= 1
        assert np.isfinite(float(af.mass)) and float(af.mass) > 0


@FUZZ
@given(st.text(max_size=200))
def test_fuzzed_airframe_text_is_an_airframe_error(text):
    with contextlib.suppress(AirframeError):
        airframe_from_toml(text)


def _paths(schema: dict, prefix: str = "") -> list[str]:
    out = []
    for key, kind in schema.items():
        out.append(prefix + key)
        if isinstance(kind, dict):
            out += _paths(kind, prefix + key + ".")
    return out


KEYS = _paths(_SCHEMA)
H1 = load_scenario("h1-setpoint")
raw_values = st.one_of(
    st.sampled_from(
        [
            "0",
            "-1",
            "inf",
            "nan",
            "-inf",
            "1e300",
            "[1,2]",
            "[1,2,3]",
            "[]",
            "true",
            '"x"',
            "[[1]]",
            "{a=1}",
            "'paper'",
            "'stable'",
            "[1, -2, 3]",
            "1e-320",
            "[nan, 0, 0]",
        ]
    ),
    st.text(max_size=12),
    numbers.map(repr),
)


@FUZZ
@given(st.one_of(st.sampled_from(KEYS), st.text(max_size=10)), raw_values)
def test_fuzzed_set_override_is_a_scenario_or_a_scenario_error(key, raw):
    try:
        dotted, value = _parse_override(f"{key}={raw}")
        sc = H1.with_overrides({dotted: value})
    except ScenarioError as exc:
        assert ":" in str(exc)
    except Exception as exc:  # the CLI's own parse error: a usage error, one line
        assert type(exc).__name__ == "BadParameter", repr(exc)
    else:
        assert isinstance(sc, Scenario)


def _mutate(ds: xr.Dataset, kind: str, name: str, size: int) -> xr.Dataset:
    if kind == "drop":
        return ds.drop_vars(name) if name in ds.variables else ds
    if kind == "reshape":
        return ds.drop_vars(name).assign(
            {name: (("time", "extra"), np.zeros((ds.sizes["time"], size)))}
        )
    if kind == "attr":
        return ds.assign_attrs({name: size})
    return ds.assign({name: (("other",), np.arange(float(size)))})


@FUZZ
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["drop", "reshape", "attr", "add"]),
            st.sampled_from(
                ["x", "u", "output", "reference", "euler", "status", "settings", "message", "time"]
            ),
            st.integers(0, 20),
        ),
        min_size=1,
        max_size=3,
    )
)
def test_fuzzed_netcdf_is_a_trajectory_or_a_trajectory_file_error(tmp_path_factory, changes):
    ds = synthetic(n=4).to_xarray()
    for kind, name, size in changes:
        try:
            ds = _mutate(ds, kind, name, size)
        except ValueError:  # xarray refuses the change itself (e.g. a coordinate)
            continue
    path = tmp_path_factory.mktemp("fuzz") / "run.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    try:
        traj = Trajectory.load(path)
    except TrajectoryFileError as exc:
        assert "run.nc" in str(exc)
    else:
        assert traj.x.shape == (len(traj.t), 13 + traj.n_rotors) and traj.n_rotors >= 1


@FUZZ
@given(st.binary(max_size=600))
def test_fuzzed_bytes_are_not_a_trajectory(tmp_path_factory, blob):
    path = tmp_path_factory.mktemp("fuzz") / "run.nc"
    path.write_bytes(b"\x89HDF\r\n\x1a\n" + blob)
    try:
        Trajectory.load(path)
    except TrajectoryFileError as exc:
        assert "run.nc" in str(exc)
