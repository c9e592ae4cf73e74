"""The bad-input catalogue through the API: each row one mistake and the error it must give (the
type, the field named, the valid range). The command line's rows are in test_bad_cli.py, the
fuzzing in test_fuzz_input.py, signals and run statuses in tests/integration/test_signals.py."""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

from tests.bad_input import case
from tests.unit.test_plots import synthetic
from trirotor import Airframe, EulerModel, QuaternionModel, preset
from trirotor.control.output_zeroing import check_gains
from trirotor.control.references import SetPoint, Switched
from trirotor.control.relaxed_hover import BrysonLimits
from trirotor.errors import InputError
from trirotor.files import replace_folder, temporary_folder, write_text_atomic
from trirotor.model.airframe import (
    AirframeError,
    airframe_from_toml,
    load_airframe,
    resolve_airframe,
)
from trirotor.model.degeneracy import DegenerateAirframeWarning
from trirotor.model.faults import LossOfEffectiveness, PropellerLost, faulted_plant
from trirotor.scenarios import ScenarioError, load_scenario
from trirotor.simulation import simulate, simulate_ensemble
from trirotor.simulation.runs import LongRunWarning, SimulationOptions, prepare
from trirotor.trajectory import Trajectory, TrajectoryFileError

PAPER = preset("paper")
QM = QuaternionModel(PAPER)
HOVER = np.array([0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1942.0, 1942.0, 1942.0], dtype=float)


def _airframe(**changes) -> Airframe:
    data = PAPER.to_dict()
    rotor = changes.pop("rotor", None)
    if rotor is not None:
        i, key, value = rotor
        data["rotors"][i][key] = value
    data.update(changes)
    return Airframe.from_dict(data)


def _dropped(key: str) -> Airframe:
    data = PAPER.to_dict()
    del data[key]
    return Airframe.from_dict(data)


# fmt: off
AIRFRAMES = [
    case("airframes", "mass-zero", lambda: _airframe(mass=0.0), AirframeError, r"mass: must be > 0, got 0\.0"),
    case("airframes", "mass-negative", lambda: _airframe(mass=-1.0), AirframeError, r"mass: must be > 0"),
    case("airframes", "mass-nan", lambda: _airframe(mass=math.nan), AirframeError, r"mass: must be finite"),
    case("airframes", "mass-inf", lambda: _airframe(mass=math.inf), AirframeError, r"mass: must be finite"),
    case("airframes", "mass-string", lambda: _airframe(mass="heavy"), AirframeError, r"mass: expected numbers of shape \(\)"),
    case("airframes", "mass-list", lambda: _airframe(mass=[1.0, 2.0]), AirframeError, r"mass: expected shape \(\), got shape \(2,\)"),
    case("airframes", "gravity-negative", lambda: _airframe(gravity=-9.81), AirframeError, r"gravity: must be >= 0"),
    case("airframes", "inertia-shape", lambda: _airframe(inertia=[[1.0, 0.0], [0.0, 1.0]]), AirframeError, r"inertia: expected shape \(3, 3\)"),
    case("airframes", "inertia-asymmetric", lambda: _airframe(inertia=[[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), AirframeError, r"inertia: must be a symmetric 3x3"),
    case("airframes", "inertia-not-definite", lambda: _airframe(inertia=np.diag([1.0, 1.0, -1.0]).tolist()), AirframeError, r"inertia: must be positive definite"),
    case("airframes", "inertia-triangle", lambda: _airframe(inertia=np.diag([1e-5, 1e-5, 1.0]).tolist()), AirframeError, r"triangle inequality I1 \+ I2 >= I3"),
    case("airframes", "inertia-nan", lambda: _airframe(inertia=np.full((3, 3), math.nan).tolist()), AirframeError, r"inertia: must be finite"),
    case("airframes", "body-drag-indefinite", lambda: _airframe(body_drag=np.diag([1.0, -1.0, 1.0]).tolist()), AirframeError, r"body_drag: must be positive semidefinite"),
    case("airframes", "no-rotors", lambda: _airframe(rotors=[]), AirframeError, r"rotors: an airframe needs at least one rotor, got 0"),
    case("airframes", "rotor-not-a-rotor", lambda: Airframe(1.0, np.eye(3), np.zeros((3, 3)), ["rotor"]), AirframeError, r"rotors\[0\]: expected a Rotor, got str"),
    case("airframes", "rotor-axis-zero", lambda: _airframe(rotor=(1, "axis", [0.0, 0.0, 0.0])), AirframeError, r"rotors\[1\]\.axis: must be a non-zero 3-vector"),
    case("airframes", "rotor-axis-shape", lambda: _airframe(rotor=(0, "axis", [0.0, 1.0])), AirframeError, r"rotors\[0\]\.axis: expected shape \(3,\)"),
    case("airframes", "rotor-position-inf", lambda: _airframe(rotor=(2, "position", [math.inf, 0.0, 0.0])), AirframeError, r"rotors\[2\]\.position: must be finite"),
    case("airframes", "rotor-thrust-negative", lambda: _airframe(rotor=(0, "thrust_coefficient", -1e-6)), AirframeError, r"rotors\[0\]\.thrust_coefficient: must be >= 0"),
    case("airframes", "rotor-spin-inertia-zero", lambda: _airframe(rotor=(0, "spin_inertia", 0.0)), AirframeError, r"rotors\[0\]\.spin_inertia: must be > 0"),
    case("airframes", "rotor-drag-negative", lambda: _airframe(rotor=(1, "drag", -1.0)), AirframeError, r"rotors\[1\]\.drag: must be >= 0"),
    case("airframes", "rotor-handedness-two", lambda: _airframe(rotor=(0, "handedness", 2)), AirframeError, r"rotors\[0\]\.handedness: must be \+1 or -1, got 2"),
    case("airframes", "rotor-handedness-bool", lambda: _airframe(rotor=(0, "handedness", True)), AirframeError, r"rotors\[0\]\.handedness: must be \+1 or -1, got True"),
    case("airframes", "missing-key", lambda: _dropped("mass"), AirframeError, r"missing key\(s\) \['mass'\]"),
    case("airframes", "unknown-key", lambda: _airframe(colour="red"), AirframeError, r"unknown key\(s\) \['colour'\]; valid keys are"),
    case("airframes", "rotors-not-a-list", lambda: _airframe(rotors={"position": [0, 0, 0]}), AirframeError, r"rotors: expected a list of tables"),
    case("airframes", "unknown-preset", lambda: resolve_airframe("octocopter"), AirframeError, r"'octocopter' is neither a preset \(\['balanced'"),
]
# fmt: on


def _degenerate_thrust() -> Airframe:
    return _airframe(rotor=(1, "thrust_coefficient", 0.0))


def _degenerate_place() -> Airframe:
    data = PAPER.to_dict()
    data["rotors"][2] = dict(data["rotors"][0])
    return Airframe.from_dict(data)


def _degenerate_all() -> Airframe:
    data = PAPER.to_dict()
    for r in data["rotors"]:
        r["thrust_coefficient"] = 0.0
    return Airframe.from_dict(data)


# fmt: off
DEGENERATE = [
    case("airframes", "degenerate-zero-thrust", _degenerate_thrust, r"rank 2 for 3 rotors: rotor 2 has zero thrust"),
    case("airframes", "degenerate-same-place", _degenerate_place, r"rank 2 for 3 rotors: rotors 1 and 3 give parallel"),
    case("airframes", "degenerate-no-thrust", _degenerate_all, r"rank 0 for 3 rotors: rotor 1 has zero thrust"),
]
# fmt: on


@pytest.mark.parametrize(("make", "error", "match"), AIRFRAMES)
def test_bad_airframe(make, error, match):
    with pytest.raises(error, match=match):
        make()


@pytest.mark.parametrize(("make", "match"), DEGENERATE)
def test_degenerate_airframe_warns_with_the_rank(make, match):
    with pytest.warns(DegenerateAirframeWarning, match=match):
        make()


def test_presets_are_not_degenerate():
    with warnings.catch_warnings():
        warnings.simplefilter("error", DegenerateAirframeWarning)
        for name in ("balanced", "hexarotor", "paper", "quadrotor", "stable"):
            preset(name)


# --------------------------------------------------------------------------- TOML files


def _write(tmp_path, name: str, content: bytes | str | None) -> str:
    path = tmp_path / name
    if content is None:
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return str(path)


def airframe_to_toml_with(table: str, key: str) -> str:
    """The paper airframe's TOML with an unknown ``key`` in its first ``table`` entry."""
    import tomli_w

    data = PAPER.to_dict()
    data[table][0][key] = "red"
    return tomli_w.dumps(data)


BINARY = bytes(range(256)) * 4
# fmt: off
TOML = [
    case("toml", "airframe-binary", "airframe", "a.toml", BINARY, r"a\.toml: not an airframe TOML file \(not UTF-8 text\)"),
    case("toml", "airframe-folder", "airframe", "a.toml", None, r"a\.toml: cannot read airframe file: Is a directory"),
    case("toml", "airframe-missing", "airframe", None, None, r"missing\.toml: cannot read airframe file: No such file"),
    case("toml", "airframe-not-toml", "airframe", "a.toml", "mass = = 1\n", r"a\.toml: not valid TOML"),
    case("toml", "airframe-empty", "airframe", "a.toml", "", r"missing key\(s\) \['body_drag', 'gravity', 'inertia', 'mass', 'name', 'rotors'\]"),
    case("toml", "airframe-rotor-scalar", "airframe", "a.toml", 'name="x"\nmass=1.0\ngravity=9.81\ninertia=[[1,0,0],[0,1,0],[0,0,1]]\nbody_drag=[[0,0,0],[0,0,0],[0,0,0]]\nrotors=[1]\n', r"rotors\[0\]: expected a table, got 1"),
    case("toml", "airframe-rotor-unknown-key", "airframe", "a.toml", airframe_to_toml_with("rotors", "colour"), r"rotors\[0\]: unknown key\(s\) \['colour'\]"),
    case("toml", "scenario-binary", "scenario", "s.toml", BINARY, r"s\.toml: not a scenario TOML file \(not UTF-8 text\)"),
    case("toml", "scenario-folder", "scenario", "s.toml", None, r"scenario '.*s\.toml': is a folder; give a scenario TOML file"),
    case("toml", "scenario-missing", "scenario", None, None, r"neither a shipped scenario \(\['h1-paper-airframe'"),
    case("toml", "scenario-not-toml", "scenario", "s.toml", "name = [", r"s\.toml: not valid TOML"),
    case("toml", "scenario-empty", "scenario", "s.toml", "", r"missing key\(s\) \['name', 'airframe', 'duration', 'reference'\]"),
    case("toml", "scenario-unknown-key", "scenario", "s.toml", 'name="a"\nairframe="paper"\nduration=1.0\nspeed=3\n[reference]\n', r"speed: unknown key; valid keys here are"),
    case("toml", "scenario-wrong-type", "scenario", "s.toml", 'name="a"\nairframe="paper"\nduration="long"\n[reference]\n', r"duration: expected float, got 'long'"),
    case("toml", "scenario-table-expected", "scenario", "s.toml", 'name="a"\nairframe="paper"\nduration=1.0\nreference=3\n', r"reference: expected a table"),
]
# fmt: on


@pytest.mark.parametrize(("kind", "name", "content", "match"), TOML)
def test_bad_file(tmp_path, kind, name, content, match):
    path = _write(tmp_path, name, content) if name else str(tmp_path / "missing.toml")
    if kind == "airframe":
        with pytest.raises(AirframeError, match=match):
            load_airframe(path)
    else:
        with pytest.raises(ScenarioError, match=match):
            load_scenario(path)


def test_airframe_text_that_is_not_toml_names_the_source():
    with pytest.raises(AirframeError, match=r"<string>: not valid TOML"):
        airframe_from_toml("[[rotors]\n")


# --------------------------------------------------------------------------- states

EULER = EulerModel(PAPER)
EULER_HOVER = np.array([0, 0, 0, 0, 0, 0, 0.1, 0.2, 0.0, 0, 0, 0, 1942.0, 1942.0, 1942.0])


def _with(x: np.ndarray, index: int, value: float) -> np.ndarray:
    x = x.copy()
    x[index] = value
    return x


def _zero_quaternion() -> np.ndarray:
    x = HOVER.copy()
    x[6:10] = 0.0
    return x


# fmt: off
STATES = [
    case("states", "too-short", QM, HOVER[:15], r"x0: expected shape \(16,\) or \(N, 16\), got \(15,\)"),
    case("states", "too-long", QM, np.append(HOVER, 1.0), r"x0: expected shape \(16,\) or \(N, 16\), got \(17,\)"),
    case("states", "three-dimensional", QM, HOVER[None, None], r"x0: expected shape \(16,\) or \(N, 16\), got \(1, 1, 16\)"),
    case("states", "nan", QM, _with(HOVER, 0, math.nan), r"x0: must be finite"),
    case("states", "inf-rotor-speed", QM, _with(HOVER, 14, math.inf), r"x0: must be finite"),
    case("states", "not-numbers", QM, ["a"] * 16, r"x0: expected an array of numbers"),
    case("states", "zero-quaternion", QM, _zero_quaternion(), r"x0: the quaternion x0\[6:10\] must have norm > 1e-6"),
    case("states", "zero-quaternion-in-batch", QM, np.stack([HOVER, _zero_quaternion()]), r"quaternion x0\[6:10\] must have norm > 1e-6 \(about 1\), got 0"),
    case("states", "euler-theta-plus-90", EULER, _with(EULER_HOVER, 7, np.pi / 2), r"theta = x0\[7\] is within 0\.06 deg of \+-90 deg.*gimbal lock"),
    case("states", "euler-theta-minus-90", EULER, _with(EULER_HOVER, 7, -np.pi / 2), r"gimbal lock.*quaternion form"),
    case("states", "euler-theta-270", EULER, _with(EULER_HOVER, 7, 1.5 * np.pi), r"gimbal lock"),
    case("states", "euler-wrong-shape", EULER, HOVER, r"x0: expected shape \(15,\) or \(N, 15\), got \(16,\)"),
]
# fmt: on


@pytest.mark.parametrize(("model", "x0", "match"), STATES)
def test_bad_initial_state(model, x0, match):
    with pytest.raises(InputError, match=match):
        prepare(model, x0, (0.0, 1.0), 11, {})


def test_euler_model_refuses_the_singularity_when_called_directly():
    """EulerModel.F, f and g on a state at theta = 90 deg: an error, not rates of 1e15."""
    x = jnp.asarray(_with(EULER_HOVER, 7, np.pi / 2))
    for call in (lambda: EULER.F(x, jnp.zeros(3)), lambda: EULER.f(x), lambda: EULER.g(x)):
        with pytest.raises(InputError, match=r"x: theta = x\[7\] .*gimbal lock"):
            call()
    assert np.all(np.isfinite(np.asarray(EULER.F(jnp.asarray(EULER_HOVER), jnp.zeros(3)))))


def test_euler_state_near_but_off_the_singularity_is_accepted():
    prepare(EULER, _with(EULER_HOVER, 7, np.radians(89.0)), (0.0, 1.0), 11, {})


# --------------------------------------------------------------------------- solver settings

# fmt: off
SOLVER = [
    case("solver", "rtol-huge", {"rtol": 1e10}, r"rtol: must be a finite number in \(0, 0\.1\], got 10000000000\.0"),
    case("solver", "rtol-zero", {"rtol": 0.0}, r"rtol: must be a finite number in \(0, 0\.1\]"),
    case("solver", "rtol-nan", {"rtol": math.nan}, r"rtol: must be a finite number in \(0, 0\.1\], got nan"),
    case("solver", "atol-negative", {"atol": -1e-9}, r"atol: must be a finite number in \(0, 1\]"),
    case("solver", "atol-string", {"atol": "tight"}, r"atol: must be a finite number in \(0, 1\], got 'tight'"),
    case("solver", "dt-inf", {"dt": math.inf}, r"dt \(s\): must be a finite number in \(0, inf\), got inf"),
    case("solver", "dt-zero", {"dt": 0.0}, r"dt \(s\): must be a finite number in \(0, inf\)"),
    case("solver", "dt-negative", {"dt": -1e-3, "solver": "rk4"}, r"dt \(s\): must be a finite number in \(0, inf\)"),
    case("solver", "rk4-without-dt", {"solver": "rk4"}, r"dt: the fixed-step 'rk4' solver needs a step dt > 0"),
    case("solver", "max-steps-zero", {"max_steps": 0}, r"max_steps: must be an integer in \[1, 1e\+09\], got 0"),
    case("solver", "max-steps-negative", {"max_steps": -5}, r"max_steps: must be an integer in \[1, 1e\+09\]"),
    case("solver", "max-steps-fraction", {"max_steps": 10.5}, r"max_steps: must be an integer"),
    case("solver", "unknown-solver", {"solver": "euler"}, r"solver: must be one of \['dopri5', 'dopri8', 'rk4', 'tsit5'\], got 'euler'"),
    case("solver", "unknown-option", {"tolerance": 1e-6}, r"options: unknown \['tolerance'\]; valid options are \['solver'"),
    case("solver", "rotor-margin-one", {"rotor_margin": 1.0}, r"rotor_margin: must be a finite number in \(0, 1\)"),
    case("solver", "alpha-rcond-negative", {"alpha_rcond": -1.0}, r"alpha_rcond: must be a finite number in \[0, 1\)"),
    case("solver", "max-position-inf", {"max_position": math.inf}, r"max_position: must be a finite number in \(0, inf\)"),
    case("solver", "max-rotor-factor-below-one", {"max_rotor_factor": 0.5}, r"max_rotor_factor: must be a finite number in \(1, inf\)"),
    case("solver", "progress-not-bool", {"progress": "yes"}, r"progress: must be true or false"),
]
# fmt: on


@pytest.mark.parametrize(("options", "match"), SOLVER)
def test_bad_solver_setting(options, match):
    with pytest.raises(InputError, match=match):
        prepare(QM, HOVER, (0.0, 1.0), 11, options)


# fmt: off
SPANS = [
    case("solver", "t1-inf", (0.0, math.inf), 11, r"t_span\[1\] \(s\): must be a finite number in \(-inf, inf\), got inf"),
    case("solver", "t0-nan", (math.nan, 1.0), 11, r"t_span\[0\] \(s\): must be a finite number"),
    case("solver", "t1-before-t0", (1.0, 0.5), 11, r"t_span: need t1 > t0, got \(1\.0, 0\.5\)"),
    case("solver", "t1-equals-t0", (1.0, 1.0), 11, r"t_span: need t1 > t0"),
    case("solver", "t-span-three", (0.0, 1.0, 2.0), 11, r"t_span: expected \(t0, t1\)"),
    case("solver", "saveat-zero", (0.0, 1.0), 0, r"saveat \(number of save times\): must be an integer in \[2, 1e\+07\], got 0"),
    case("solver", "saveat-one", (0.0, 1.0), 1, r"saveat \(number of save times\): must be an integer in \[2"),
    case("solver", "saveat-fraction", (0.0, 1.0), 2.5, r"saveat \(number of save times\): must be an integer"),
    case("solver", "saveat-outside", (0.0, 1.0), [0.0, 2.0], r"saveat: times must be strictly increasing and inside t_span = \[0, 1\] s"),
    case("solver", "saveat-decreasing", (0.0, 1.0), [0.5, 0.2], r"saveat: times must be strictly increasing"),
    case("solver", "saveat-repeated", (0.0, 1.0), [0.5, 0.5], r"saveat: times must be strictly increasing"),
    case("solver", "saveat-empty", (0.0, 1.0), [], r"saveat: expected a non-empty 1-D array"),
    case("solver", "saveat-nan", (0.0, 1.0), [0.0, math.nan], r"saveat: expected a non-empty 1-D array of finite times"),
]
# fmt: on


@pytest.mark.parametrize(("t_span", "saveat", "match"), SPANS)
def test_bad_span(t_span, saveat, match):
    with pytest.raises(InputError, match=match):
        prepare(QM, HOVER, t_span, saveat, {})


# fmt: off
COST = [
    case("solver", "fixed-steps-over-limit", {"solver": "rk4", "dt": 1e-3, "max_steps": 1000}, (0.0, 10.0), InputError, r"dt: 0\.001 s over 10 s takes 1e\+04 steps, more than max_steps = 1000"),
    case("solver", "fixed-steps-long-run-warns", {"solver": "rk4", "dt": 1e-4, "max_steps": 10**9}, (0.0, 1e4), LongRunWarning, r"long run: 1e\+08 fixed steps of 0\.0001 s over 10000 s \(about \d+ s on the numba backend"),
    case("solver", "adaptive-long-run-warns", {}, (0.0, 1e6), LongRunWarning, r"long run: 1e\+06 s of simulated time with adaptive steps"),
]
# fmt: on


@pytest.mark.parametrize(("options", "t_span", "kind", "match"), COST)
def test_cost_is_estimated_before_the_run(options, t_span, kind, match):
    if issubclass(kind, Warning):
        with pytest.warns(kind, match=match):
            prepare(QM, HOVER, t_span, 11, options)
    else:
        with pytest.raises(kind, match=match):
            prepare(QM, HOVER, t_span, 11, options)


class _ShownError(Exception):
    """Raised by the test's warnings.showwarning: where the warning points."""


@pytest.mark.parametrize("entry", ["simulate", "simulate_ensemble"])
def test_the_long_run_warning_names_the_callers_line(entry):
    """The warning points at the user's call (this file), whatever depth it is raised at; it is
    raised before the run starts, so showwarning stops the call there."""

    def show(message, category, filename, lineno, file=None, line=None):
        raise _ShownError(filename)

    args = {"simulate": (QM, None, HOVER), "simulate_ensemble": ([QM], [None], [HOVER])}[entry]
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        with pytest.raises(_ShownError) as shown:
            {"simulate": simulate, "simulate_ensemble": simulate_ensemble}[entry](*args, (0.0, 1e6))
    assert shown.value.args[0] == __file__


def test_default_options_are_valid():
    SimulationOptions()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        prepare(QM, HOVER, (0.0, 100.0), 11, {})


# --------------------------------------------------------------------------- controllers

# fmt: off
CONTROLLERS = [
    case("controllers", "weights-negative", lambda: check_gains([1.0, -1.0, 1.0], None), r"weights\[1\]: must be a finite number in \[0, 1e\+12\], got -1\.0"),
    case("controllers", "weights-nan", lambda: check_gains([math.nan], None), r"weights\[0\]: must be a finite number in \[0, 1e\+12\]"),
    case("controllers", "weights-all-zero", lambda: check_gains([0.0, 0.0, 0.0], None), r"weights: at least one weight must be > 0"),
    case("controllers", "weights-empty", lambda: check_gains([], None), r"weights: expected at least one number, got \[\]"),
    case("controllers", "weights-string", lambda: check_gains("1,2,3", None), r"weights: expected a list of numbers, got '1,2,3'"),
    case("controllers", "weights-text-entries", lambda: check_gains(["a"], None), r"weights\[0\]: must be a finite number"),
    case("controllers", "poles-positive", lambda: check_gains(None, [1.0, 2.0, 3.0]), r"poles\[0\] \(1/s\): must be a finite number in \[-1e\+06, 0\), got 1\.0"),
    case("controllers", "poles-zero", lambda: check_gains(None, [-1.0, 0.0, -2.0]), r"poles\[1\] \(1/s\): must be a finite number in \[-1e\+06, 0\)"),
    case("controllers", "poles-inf", lambda: check_gains(None, [-math.inf]), r"poles\[0\] \(1/s\): must be a finite number"),
    case("controllers", "weights-and-poles", lambda: check_gains([1.0], [-1.0]), r"weights, poles: give one of them"),
    case("controllers", "input-weight-zero", lambda: check_gains(None, None, 0.0), r"input_weight: must be a finite number in \(0, inf\), got 0\.0"),
    case("controllers", "limits-zero", lambda: BrysonLimits(tilt=0.0), r"limits\.tilt: must be a finite number in \(0, inf\)"),
    case("controllers", "limits-negative", lambda: BrysonLimits(position=-1.0), r"limits\.position: must be a finite number in \(0, inf\)"),
    case("controllers", "limits-nan", lambda: BrysonLimits(jerk=math.nan), r"limits\.jerk: must be a finite number"),
    case("controllers", "switch-shaping", lambda: Switched(SetPoint([0, 0, 0]), SetPoint([1, 0, 0]), 1.0, shaping="ramp"), r"shaping: must be 'step' or 'minimum_jerk', got 'ramp'"),
    case("controllers", "switch-duration-zero", lambda: Switched(SetPoint([0, 0, 0]), SetPoint([1, 0, 0]), 1.0, shaping="minimum_jerk", duration=0.0), r"duration \(s\): must be a finite number in \(0, inf\)"),
]
# fmt: on


@pytest.mark.parametrize(("make", "match"), CONTROLLERS)
def test_bad_controller(make, match):
    with pytest.raises(InputError, match=match):
        make()


# --------------------------------------------------------------------------- plant faults


def _faulted(faults):
    """A run of the paper's trirotor (rotors 1..3) with ``faults``; refused before any work."""
    return lambda: simulate(QM, None, HOVER, (0.0, 1.0), faults=faults)


# fmt: off
FAULTS = [
    case("faults", "rotor-does-not-exist", _faulted([PropellerLost(4, 0.5)]), r"faults\[0\]\.rotor \(1-based\): must be an integer in \[1, 3\], got 4"),
    case("faults", "rotor-does-not-exist-second", _faulted([PropellerLost(1, 0.5), LossOfEffectiveness(7, 0.6, 0.5)]), r"faults\[1\]\.rotor \(1-based\): must be an integer in \[1, 3\], got 7"),
    case("faults", "rotor-zero", lambda: PropellerLost(0, 0.5), r"PropellerLost\.rotor \(1-based\): must be an integer in \[1, inf\), got 0"),
    case("faults", "rotor-fraction", lambda: LossOfEffectiveness(1.5, 0.5, 0.5), r"LossOfEffectiveness\.rotor \(1-based\): must be an integer in \[1, inf\), got 1\.5"),
    case("faults", "factor-zero", lambda: LossOfEffectiveness(1, 0.5, 0.0), r"LossOfEffectiveness\.factor: must be a finite number in \(0, 1\), got 0\.0"),
    case("faults", "factor-one", lambda: LossOfEffectiveness(1, 0.5, 1.0), r"LossOfEffectiveness\.factor: must be a finite number in \(0, 1\), got 1\.0"),
    case("faults", "factor-above-one", lambda: LossOfEffectiveness(1, 0.5, 1.5), r"LossOfEffectiveness\.factor: must be a finite number in \(0, 1\), got 1\.5"),
    case("faults", "factor-nan", lambda: LossOfEffectiveness(1, 0.5, math.nan), r"LossOfEffectiveness\.factor: must be a finite number in \(0, 1\), got nan"),
    case("faults", "time-nan", lambda: PropellerLost(1, math.nan), r"PropellerLost\.time \(s\): must be a finite number in \(-inf, inf\), got nan"),
    case("faults", "time-inf", lambda: LossOfEffectiveness(1, math.inf, 0.5), r"LossOfEffectiveness\.time \(s\): must be a finite number in \(-inf, inf\), got inf"),
    case("faults", "not-a-fault", _faulted(["rotor 1 at 0.5 s"]), r"faults\[0\]: expected a PropellerLost or LossOfEffectiveness, got 'rotor 1 at 0\.5 s'"),
    case("faults", "one-fault-not-a-list", _faulted(PropellerLost(1, 0.5)), r"faults: expected a list of faults, got the one fault PropellerLost\(rotor=1, time=0\.5\)"),
    case("faults", "ensemble-lists", lambda: simulate_ensemble([QM, QM], [None, None], [HOVER, HOVER], (0.0, 1.0), faults=[[]]), r"faults: need one list per run \(2\), got 1"),
]
# fmt: on


@pytest.mark.parametrize(("make", "match"), FAULTS)
def test_bad_fault(make, match):
    with pytest.raises(InputError, match=match):
        make()


# --------------------------------------------------------------------------- scenario values

H1 = load_scenario("h1-setpoint")
# fmt: off
SCENARIOS = [
    case("scenarios", "duration-zero", {"duration": 0}, r"duration: must be a finite number in \(0, 1e\+09\], got 0"),
    case("scenarios", "duration-inf", {"duration": math.inf}, r"duration: must be a finite number in \(0, 1e\+09\], got inf"),
    case("scenarios", "duration-negative", {"duration": -3.0}, r"duration: must be a finite number in \(0, 1e\+09\]"),
    case("scenarios", "duration-text", {"duration": "long"}, r"duration: expected float, got 'long'"),
    case("scenarios", "saveat-zero", {"saveat": 0}, r"saveat: must be an integer in \[2, 1e\+07\], got 0"),
    case("scenarios", "saveat-float", {"saveat": 10.5}, r"saveat: expected int, got 10\.5"),
    case("scenarios", "name-with-slash", {"name": "../escape"}, r"name: must be letters, digits, '\.', '_' or '-' \(it names the output file\)"),
    case("scenarios", "name-empty", {"name": ""}, r"name: must be letters, digits"),
    case("scenarios", "airframe-unknown", {"airframe": "octocopter"}, r"airframe: 'octocopter' is neither a preset"),
    case("scenarios", "reaction-unknown", {"reaction": "magic"}, r"reaction: must be one of \['physical', 'paper'\], got 'magic'"),
    case("scenarios", "rotor-drag-unknown", {"rotor_drag": "none"}, r"rotor_drag: must be one of \['absolute', 'relative'\]"),
    case("scenarios", "reference-kind", {"reference.kind": "lemniscate"}, r"reference\.kind: must be one of \['setpoint', 'spiral', 'circle'\], got 'lemniscate'"),
    case("scenarios", "reference-center-short", {"reference.center": [1, 2]}, r"reference\.center: expected 3 finite numbers, got \[1, 2\]"),
    case("scenarios", "reference-center-text", {"reference.center": ["a", "b", "c"]}, r"reference\.center: expected 3 finite numbers, got \['a', 'b', 'c'\]"),
    case("scenarios", "reference-radius-negative", {"reference.radius": -1.0}, r"reference\.radius: must be a finite number in \[0, 1e\+06\]"),
    case("scenarios", "reference-frequency-nan", {"reference.frequency": math.nan}, r"reference\.frequency: must be a finite number in \[-1000, 1000\], got nan"),
    case("scenarios", "switch-duration-zero", {"reference.switch.duration": 0.0}, r"reference\.switch\.duration: must be a finite number in \(0, 1e\+09\]"),
    case("scenarios", "switch-shaping", {"reference.switch.shaping": "ramp"}, r"reference\.switch\.shaping: must be one of \['step', 'minimum_jerk'\]"),
    case("scenarios", "switch-time-inf", {"reference.switch.time": math.inf}, r"reference\.switch\.time: must be a finite number"),
    case("scenarios", "controller-kind", {"controller.kind": "pid"}, r"controller\.kind: must be one of \['output_zeroing', 'relaxed_hover'"),
    case("scenarios", "controller-weights-negative", {"controller.weights": [1, -2, 3]}, r"controller\.weights\[1\]: must be a finite number in \[0, 1e\+12\], got -2"),
    case("scenarios", "controller-poles-positive", {"controller.poles": [1, 2, 3]}, r"controller\.poles\[0\] \(1/s\): must be a finite number in \[-1e\+06, 0\), got 1"),
    case("scenarios", "controller-weights-not-list", {"controller.weights": 3}, r"controller\.weights: expected list, got 3"),
    case("scenarios", "controller-max-error-zero", {"controller.max_error": 0.0}, r"controller\.max_error: must be a finite number in \(0, 1e\+06\]"),
    case("scenarios", "controller-limit-negative", {"controller.limits.tilt": -0.1}, r"controller\.limits\.tilt: must be a finite number in \(0, inf\)"),
    case("scenarios", "controller-limit-unknown", {"controller.limits.speed": 1.0}, r"controller\.limits\.speed: unknown key"),
    case("scenarios", "initial-position-inf", {"initial.position": [0, 0, math.inf]}, r"initial\.position: expected 3 finite numbers"),
    case("scenarios", "initial-spinning-text", {"initial.spinning": "yes"}, r"initial\.spinning: expected true or false, got 'yes'"),
    case("scenarios", "solver-rtol-huge", {"solver.rtol": 1e10}, r"solver\.rtol: must be a finite number in \(0, 0\.1\], got 10000000000\.0"),
    case("scenarios", "solver-dt-inf", {"solver.dt": math.inf}, r"solver\.dt \(s\): must be a finite number in \(0, inf\), got inf"),
    case("scenarios", "solver-max-steps-zero", {"solver.max_steps": 0}, r"solver\.max_steps: must be an integer in \[1, 1e\+09\], got 0"),
    case("scenarios", "solver-unknown-solver", {"solver.solver": "euler"}, r"solver\.solver: must be one of \['dopri5'"),
    case("scenarios", "solver-unknown-key", {"solver.tolerance": 1e-3}, r"solver\.tolerance: unknown key; valid keys here are \['atol', 'dt'"),
    case("scenarios", "override-into-a-value", {"duration.x": 1.0}, r"duration\.x: duration is not a table"),
    case("scenarios", "unknown-top-key", {"colour": "red"}, r"colour: unknown key; valid keys here are"),
    case("scenarios", "fault-rotor-does-not-exist", {"fault": {"kind": "propeller_lost", "rotors": [4], "time": 1.0}}, r"fault\.rotors: rotor\(s\) \[4\] do not exist; valid rotors are 1\.\.3"),
    case("scenarios", "fault-all-rotors", {"fault": {"kind": "propeller_lost", "rotors": [1, 2, 3], "time": 1.0}}, r"fault\.rotors: all 3 rotors failed; at least one must work"),
    case("scenarios", "fault-rotor-fraction", {"fault": {"kind": "propeller_lost", "rotors": [1.5], "time": 1.0}}, r"fault\.rotors: expected rotor numbers in 1\.\.3 \(1-based\), got \[1\.5\]"),
    case("scenarios", "fault-factor-one", {"fault": {"kind": "loss_of_effectiveness", "rotors": [1], "time": 1.0, "factor": 1.0}}, r"fault\.factor: must be a finite number in \(0, 1\), got 1\.0"),
    case("scenarios", "fault-factor-missing", {"fault": {"kind": "loss_of_effectiveness", "rotors": [1], "time": 1.0}}, r"fault\.factor: missing; a \[fault\] table needs kind, rotors and time"),
    case("scenarios", "fault-factor-not-taken", {"fault": {"kind": "propeller_lost", "rotors": [1], "time": 1.0, "factor": 0.5}}, r"fault\.factor: only a loss_of_effectiveness fault takes it, not 'propeller_lost'"),
    case("scenarios", "fault-kind-unknown", {"fault": {"kind": "exploded", "rotors": [1], "time": 1.0}}, r"fault\.kind: must be one of \['stopped', 'stuck', 'propeller_lost', 'loss_of_effectiveness'\], got 'exploded'"),
    case("scenarios", "fault-time-after-end", {"fault": {"kind": "propeller_lost", "rotors": [1], "time": 30.0}}, r"fault\.time \(s\): must be a finite number in \[0, 30\), got 30\.0"),
    case("scenarios", "fault-unknown-key", {"fault.when": 1.0}, r"fault\.when: unknown key; valid keys here are \['factor', 'kind', 'rotors', 'time', 'torque'\]"),
    case("scenarios", "fault-motor-without-torques", {"fault": {"kind": "stopped", "rotors": [1], "time": 1.0}}, r"fault\.kind: a stopped motor acts on commanded torques, which controller\.kind 'output_zeroing' does not give; use one of \['relaxed_hover', 'recovery'\]"),
    case("scenarios", "fault-stuck-torque-inf", {"controller.kind": "relaxed_hover", "fault": {"kind": "stuck", "rotors": [1], "time": 1.0, "torque": math.inf}}, r"fault\.torque \(N m\): must be a finite number in \(-inf, inf\), got inf"),
    case("scenarios", "recovery-without-fault", {"controller.kind": "recovery"}, r"controller\.kind: 'recovery' needs a \[fault\] table"),
    case("scenarios", "delay-without-recovery", {"controller.delay": 0.05}, r"controller\.delay: only controller\.kind = 'recovery' has a detection delay"),
    case("scenarios", "delay-negative", {"controller.kind": "recovery", "controller.delay": -0.1, "fault": {"kind": "stopped", "rotors": [1], "time": 1.0}}, r"controller\.delay: must be a finite number in \[0, 1e\+09\], got -0\.1"),
    case("scenarios", "solver-rotor-margin-zero", {"solver.rotor_margin": 0.0}, r"solver\.rotor_margin: must be a finite number in \(0, 1\), got 0\.0"),
]
# fmt: on


@pytest.mark.parametrize(("overrides", "match"), SCENARIOS)
def test_bad_scenario_value(overrides, match):
    with pytest.raises(ScenarioError, match=match):
        H1.with_overrides(overrides)


# --------------------------------------------------------------------------- results files


def _dataset(**changes) -> xr.Dataset:
    ds = synthetic(n=5).to_xarray()
    for name, value in changes.items():
        if value is None:
            ds = ds.drop_vars(name) if name in ds.variables else ds
            ds.attrs.pop(name, None)
        else:
            ds = value(ds)
    return ds


def _rotors(n: int):
    def change(ds: xr.Dataset) -> xr.Dataset:
        u = np.zeros((ds.sizes["time"], n))
        return ds.drop_vars(["u", "rotor"]).assign(u=(("time", "rotor"), u))

    return change


def _states(n: int):
    def change(ds: xr.Dataset) -> xr.Dataset:
        x = np.zeros((ds.sizes["time"], n))
        return ds.drop_vars(["x", "state", "state_units"]).assign(x=(("time", "state"), x))

    return change


def _repeat_time(ds: xr.Dataset) -> xr.Dataset:
    t = ds["time"].values.copy()
    t[-1] = t[-2]
    return ds.assign_coords(time=("time", t))


def _nan_state(ds: xr.Dataset) -> xr.Dataset:
    x = ds["x"].values.copy()
    x[2, 0] = np.nan
    return ds.assign(x=(("time", "state"), x))


# fmt: off
RESULTS = [
    case("results", "missing-x", {"x": None}, r"not a trirotor trajectory: missing variable\(s\) \['x'\]"),
    case("results", "missing-u-and-output", {"u": None, "output": None}, r"missing variable\(s\) \['u', 'output'\]"),
    case("results", "missing-status", {"status": None}, r"missing attribute\(s\) \['status'\]"),
    case("results", "settings-not-json", {"settings": lambda ds: ds.assign_attrs(settings="{oops")}, r"attribute 'settings' is not a JSON object"),
    case("results", "rotors-negative-eight", {"x": _states(5)}, r"5 states, expected 13 \+ n with n >= 1"),
    case("results", "rotors-mismatch", {"u": _rotors(4)}, r"4 rotors for 16 states \(n_rotors = 3\)"),
    case("results", "transposed", {"x": lambda ds: ds.assign(x=ds["x"].transpose())}, r"variable 'x' has dimensions \('state', 'time'\), expected \('time', 'state'\)"),
    case("results", "repeated-time", {"time": _repeat_time}, r"Trajectory\.t: times must be strictly increasing \(unique samples\)"),
    case("results", "nan-state", {"x": _nan_state}, r"Trajectory\.x: contains non-finite values"),
]
# fmt: on


@pytest.mark.parametrize(("changes", "match"), RESULTS)
def test_bad_trajectory_file(tmp_path, changes, match):
    path = tmp_path / "run.nc"
    _dataset(**changes).to_netcdf(path, engine="h5netcdf")
    with pytest.raises(TrajectoryFileError, match=match):
        Trajectory.load(path)


# fmt: off
FILES = [
    case("results", "foreign-netcdf", lambda p: xr.Dataset({"temperature": ("t", np.arange(3.0))}).to_netcdf(p, engine="h5netcdf"), r"missing variable\(s\) \['x', 'u', 'output', 'reference', 'time'\]"),
    case("results", "not-netcdf", lambda p: p.write_bytes(BINARY), r"is not a NetCDF \(HDF5\) file"),
    case("results", "text-file", lambda p: p.write_text("x = 1\n"), r"is not a NetCDF \(HDF5\) file"),
    case("results", "empty-file", lambda p: p.write_bytes(b""), r"is not a NetCDF \(HDF5\) file"),
    case("results", "folder", lambda p: p.mkdir(), r"run\.nc is a folder; expected a NetCDF file"),
    case("results", "missing", lambda p: None, r"run\.nc does not exist"),
]
# fmt: on


@pytest.mark.parametrize(("make", "match"), FILES)
def test_not_a_trajectory_file(tmp_path, make, match):
    path = tmp_path / "run.nc"
    make(path)
    with pytest.raises(TrajectoryFileError, match=match):
        Trajectory.load(path)


# fmt: off
ARRAYS = [
    case("results", "array-t-2d", {"t": np.zeros((2, 2))}, r"Trajectory\.t: expected shape \(T,\)"),
    case("results", "array-u-columns", {"u": np.zeros((5, 2))}, r"Trajectory\.u: expected shape \(5, 3\), got \(5, 2\)"),
    case("results", "array-reference-columns", {"reference": np.zeros((5, 2))}, r"Trajectory\.reference: expected 0 or 3 columns"),
    case("results", "array-x-too-narrow", {"x": np.zeros((5, 13))}, r"Trajectory\.x: expected shape \(T, 13 \+ n\) with n >= 1 rotors"),
]
# fmt: on


@pytest.mark.parametrize(("changes", "match"), ARRAYS)
def test_bad_trajectory_arrays(changes, match):
    good = synthetic(n=5)
    fields = {k: getattr(good, k) for k in ("t", "x", "u", "output", "reference")}
    with pytest.raises(ValueError, match=match):
        Trajectory(**{**fields, **changes}, status="completed", message="")


def test_saved_file_round_trips_and_follows_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        path = synthetic(n=5).save(tmp_path / "run.nc")
    finally:
        os.umask(old)
    assert (path.stat().st_mode & 0o777) == 0o640
    back = Trajectory.load(path)
    assert np.all(np.diff(back.t) > 0) and back.n_rotors == 3


# --------------------------------------------------------------------------- written results


def _dead_pid() -> int:
    import subprocess

    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def _leftover(tmp_path, pid: int, folder: bool) -> Path:
    path = tmp_path / f".run.nc.{pid}.tmp-abc"
    if folder:
        path.mkdir()
        (path / "half.png").write_bytes(b"half")
    else:
        path.write_bytes(b"half a file")
    return path


# fmt: off
LEFTOVERS = [
    case("results", "leftover-file-of-a-killed-run-removed", "dead", False, False),
    case("results", "leftover-folder-of-a-killed-run-removed", "dead", True, False),
    case("results", "temporary-file-of-a-live-process-kept", "live", False, True),
]
# fmt: on


@pytest.mark.parametrize(("who", "folder", "kept"), LEFTOVERS)
def test_leftovers_of_killed_runs_are_removed_by_the_next_write(tmp_path, who, folder, kept):
    pid = _dead_pid() if who == "dead" else os.getppid()
    leftover = _leftover(tmp_path, pid, folder)
    synthetic(n=5).save(tmp_path / "run.nc")
    assert leftover.exists() == kept
    assert (tmp_path / "run.nc").is_file()


def test_folder_is_replaced_by_rename_and_follows_the_umask(tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    (out / "old.txt").write_text("old")
    old = os.umask(0o027)
    try:
        with temporary_folder(out) as work:
            write_text_atomic(work / "new.txt", "new")
            replace_folder(work, out)
    finally:
        os.umask(old)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"]
    assert (out.stat().st_mode & 0o777) == 0o750
    assert ((out / "new.txt").stat().st_mode & 0o777) == 0o640


def test_a_failed_swap_keeps_the_old_folder(tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(FileNotFoundError):
        replace_folder(tmp_path / "never-made", out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]
    assert (out / "old.txt").read_text() == "old"


def test_the_end_time_saved_twice_is_kept_once_and_interp_works():
    """Both backends save ts and t1 (SaveAt(ts, t1=True)); a completed run has t1 = ts[-1]."""
    from trirotor.simulation.runs import trajectory

    good = synthetic(n=5)
    twice = [
        np.concatenate([a, a[-1:]]) for a in (good.t, good.x, good.u, good.output, good.reference)
    ]
    traj = trajectory(*twice, "completed", 0.0, {}, faulted_plant(QM), None)
    assert len(traj.t) == 5 and np.all(np.diff(traj.t) > 0)
    traj.to_xarray().interp(time=[0.5, 9.5])  # failed on the repeated sample
