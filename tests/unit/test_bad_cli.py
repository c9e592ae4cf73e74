"""The bad-input catalogue through the command line, in process: every subcommand and option
gives one line naming the problem and exit code 2, never a traceback; outputs are checked before
any work; internal errors exit 1 with a hint, and ``--debug`` shows their traceback."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import tomli_w
from typer.testing import CliRunner

from tests.bad_input import case
from tests.unit.test_plots import synthetic
from trirotor import preset
from trirotor.cli import app

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    """Real files for the cases: {name} in a case's arguments is replaced by its path."""
    d = tmp_path_factory.mktemp("bad-cli")
    (d / "bin.toml").write_bytes(bytes(range(256)) * 4)
    (d / "folder").mkdir()
    (d / "file").write_text("not a folder\n")
    synthetic(n=11).save(d / "run.nc")
    import xarray as xr

    xr.Dataset({"temperature": ("t", [1.0, 2.0])}).to_netcdf(d / "foreign.nc", engine="h5netcdf")
    data = preset("paper").to_dict()
    data["mass"] = 0.0
    (d / "massless.toml").write_text(tomli_w.dumps(data))
    data = preset("paper").to_dict()
    data["rotors"][0]["thrust_coefficient"] = 0.0
    (d / "k0.toml").write_text(tomli_w.dumps(data))
    return {p.name.split(".")[0]: str(p) for p in d.iterdir()} | {"missing": str(d / "absent")}


# fmt: off
CASES = [
    # model
    case("cli", "model-unknown-preset", ["model", "octocopter"], r"airframe: 'octocopter' is neither a preset \(\['balanced'"),
    case("cli", "model-binary-toml", ["model", "{bin}"], r"bin\.toml: not an airframe TOML file \(not UTF-8 text\)"),
    case("cli", "model-folder", ["model", "{folder}"], r"folder: cannot read airframe file: Is a directory"),
    case("cli", "model-missing-toml", ["model", "{missing}.toml"], r"absent\.toml: cannot read airframe file: No such file"),
    case("cli", "model-massless", ["model", "{massless}"], r"mass: must be > 0, got 0\.0"),
    case("cli", "model-reaction", ["model", "paper", "--reaction", "magic"], r"Invalid value for '--reaction'.*'magic' is not one of 'physical', 'paper'"),
    case("cli", "model-rotor-drag", ["model", "paper", "--rotor-drag", "none"], r"Invalid value for '--rotor-drag'.*'none' is not one of 'absolute', 'relative'"),
    case("cli", "model-unknown-option", ["model", "paper", "--colour", "red"], r"No such option: --colour"),
    case("cli", "model-extra-argument", ["model", "paper", "hexarotor"], r"Got unexpected extra argument\(s\) \(hexarotor\)"),
    # analyze
    case("cli", "analyze-unknown-preset", ["analyze", "octocopter"], r"'octocopter' is neither a preset"),
    case("cli", "analyze-binary-toml", ["analyze", "{bin}"], r"not an airframe TOML file"),
    case("cli", "analyze-massless", ["analyze", "{massless}"], r"mass: must be > 0"),
    case("cli", "analyze-reaction", ["analyze", "paper", "--reaction", "both"], r"Invalid value for '--reaction'"),
    case("cli", "analyze-json-value", ["analyze", "paper", "--json=yes"], r"Option '--json' does not take a value"),
    # simulate: the scenario
    case("cli", "simulate-no-scenario", ["simulate"], r"Missing argument 'scenario'"),
    case("cli", "simulate-unknown-scenario", ["simulate", "h9-loop"], r"scenario 'h9-loop': neither a shipped scenario \(\['h1-paper-airframe'"),
    case("cli", "simulate-folder-scenario", ["simulate", "{folder}"], r"folder': is a folder; give a scenario TOML file"),
    case("cli", "simulate-binary-scenario", ["simulate", "{bin}"], r"bin\.toml: not a scenario TOML file \(not UTF-8 text\)"),
    case("cli", "simulate-airframe-scenario", ["simulate", "{massless}"], r"mass: unknown key; valid keys here are \['airframe', 'controller'"),
    # simulate --set
    case("cli", "set-weights-short", ["simulate", "h1-setpoint", "--set", "controller.weights=[1,2]"], r"controller\.weights: need 3 weights \(one per chain level, the relative degree\), got 2"),
    case("cli", "set-saveat-zero", ["simulate", "h1-setpoint", "--set", "saveat=0"], r"saveat: must be an integer in \[2, 1e\+07\], got 0"),
    case("cli", "set-poles-positive", ["simulate", "h1-setpoint", "--set", "controller.poles=[1,2,3]"], r"controller\.poles\[0\] \(1/s\): must be a finite number in \[-1e\+06, 0\), got 1"),
    case("cli", "set-no-equals", ["simulate", "h1-setpoint", "--set", "duration"], r"--set 'duration': expected key=value, e\.g\. reference\.frequency=0\.5"),
    case("cli", "set-no-key", ["simulate", "h1-setpoint", "--set", "=3"], r"--set '=3': expected key=value"),
    case("cli", "set-duration-inf", ["simulate", "h1-setpoint", "--set", "duration=inf"], r"duration: must be a finite number in \(0, 1e\+09\], got inf"),
    case("cli", "set-duration-text", ["simulate", "h1-setpoint", "--set", "duration=long"], r"duration: expected float, got 'long'"),
    case("cli", "set-rtol-huge", ["simulate", "h1-setpoint", "--set", "solver.rtol=1e10"], r"solver\.rtol: must be a finite number in \(0, 0\.1\]"),
    case("cli", "set-dt-inf", ["simulate", "h1-setpoint", "--set", "solver.dt=inf"], r"solver\.dt \(s\): must be a finite number in \(0, inf\), got inf"),
    case("cli", "set-max-steps-zero", ["simulate", "h1-setpoint", "--set", "solver.max_steps=0"], r"solver\.max_steps: must be an integer in \[1, 1e\+09\], got 0"),
    case("cli", "set-unknown-key", ["simulate", "h1-setpoint", "--set", "colour=red"], r"colour: unknown key; valid keys here are"),
    case("cli", "set-name-escapes", ["simulate", "h1-setpoint", "--set", "name='../x'"], r"name: must be letters, digits"),
    case("cli", "set-fault-rotor-missing", ["simulate", "quadrotor-rotor-failure", "--set", "fault.rotors=[5]"], r"fault\.rotors: rotor\(s\) \[5\] do not exist; valid rotors are 1\.\.4"),
    case("cli", "set-binary-airframe", ["simulate", "h1-setpoint", "--set", "airframe='{bin}'"], r"not an airframe TOML file \(not UTF-8 text\)"),
    case("cli", "set-center-short", ["simulate", "h3-circle", "--set", "reference.center=[1,2]"], r"reference\.center: expected 3 finite numbers, got \[1, 2\]"),
    case("cli", "set-kind-unknown", ["simulate", "h1-setpoint", "--set", "controller.kind=pid"], r"controller\.kind: must be one of \['output_zeroing'"),
    case("cli", "set-limit-negative", ["simulate", "relaxed-hover", "--set", "controller.limits.tilt=-1"], r"controller\.limits\.tilt: must be a finite number in \(0, inf\), got -1"),
    # simulate --out: checked before the work
    case("cli", "simulate-out-is-a-file", ["simulate", "h1-setpoint", "--out", "{file}"], r"out: .*file exists and is not a folder"),
    case("cli", "simulate-out-parent-missing", ["simulate", "h1-setpoint", "--out", "{missing}/deeper"], r"out: .*deeper: the folder .*absent does not exist"),
    case("cli", "simulate-out-under-a-file", ["simulate", "h1-setpoint", "--out", "{file}/x"], r"out: .*x: .*file is not a folder"),
    # animate
    case("cli", "animate-speed-zero", ["animate", "{run}", "--speed", "0"], r"speed: must be a finite number in \(0, inf\), got 0\.0"),
    case("cli", "animate-speed-negative", ["animate", "{run}", "--speed", "-2"], r"speed: must be a finite number in \(0, inf\), got -2\.0"),
    case("cli", "animate-speed-nan", ["animate", "{run}", "--speed", "nan"], r"speed: must be a finite number in \(0, inf\), got nan"),
    case("cli", "animate-speed-text", ["animate", "{run}", "--speed", "fast"], r"Invalid value for '--speed': Input should be a valid number"),
    case("cli", "animate-speed-tiny", ["animate", "{run}", "--speed", "1e-9", "--out", "{folder}/m.gif"], r"speed: 1e-09 makes 2\.5e\+11 frames of a 10 s run; the limit is 100000 frames, so speed must be >= 0\.0025"),
    case("cli", "animate-quadrotor-on-trirotor", ["animate", "{run}", "--airframe", "quadrotor"], r"airframe: 'quadrotor' has 4 rotors, the trajectory 3; give an airframe with 3 rotors"),
    case("cli", "animate-airframe-unknown", ["animate", "{run}", "--airframe", "octocopter"], r"'octocopter' is neither a preset"),
    case("cli", "animate-binary-file", ["animate", "{bin}"], r"trajectory: .*bin\.toml is not a NetCDF \(HDF5\) file"),
    case("cli", "animate-foreign-netcdf", ["animate", "{foreign}"], r"foreign\.nc: not a trirotor trajectory: missing variable\(s\) \['x', 'u'"),
    case("cli", "animate-folder", ["animate", "{folder}"], r"trajectory: .*folder is a folder; expected a NetCDF file"),
    case("cli", "animate-missing", ["animate", "{missing}.nc"], r"trajectory: .*absent\.nc does not exist"),
    case("cli", "animate-out-folder", ["animate", "{run}", "--out", "{folder}"], r"out: .*folder is a folder; give a file name"),
    case("cli", "animate-out-suffix", ["animate", "{run}", "--out", "{folder}/m.avi"], r"out: .*m\.avi: the movie must end in \.mp4 or \.gif"),
    case("cli", "animate-out-parent-missing", ["animate", "{run}", "--out", "{missing}/m.mp4"], r"out: .*m\.mp4: the folder .*absent does not exist"),
    case("cli", "animate-no-file", ["animate"], r"Missing argument 'trajectory'"),
    # reproduce and bench: the output folder before the work
    case("cli", "reproduce-out-is-a-file", ["reproduce", "--out", "{file}"], r"out: .*file exists and is not a folder"),
    case("cli", "reproduce-out-parent-missing", ["reproduce", "--out", "{missing}/report"], r"out: .*report: the folder .*absent does not exist"),
    case("cli", "reproduce-extra-argument", ["reproduce", "now"], r"Got unexpected extra argument\(s\) \(now\)"),
    case("cli", "reproduce-quick-value", ["reproduce", "--quick=1"], r"Option '--quick' does not take a value"),
    case("cli", "bench-out-is-a-file", ["bench", "--out", "{file}"], r"out: .*file exists and is not a folder"),
    case("cli", "bench-out-parent-missing", ["bench", "--out", "{missing}/b"], r"out: .*b: the folder .*absent does not exist"),
    # the command itself
    case("cli", "unknown-command", ["fly"], r"No such command 'fly'"),
    case("cli", "unknown-global-option", ["--verbose", "model"], r"No such option: --verbose"),
    case("cli", "debug-without-command", ["--debug"], r"Missing command"),
]
# fmt: on


def _args(template: list[str], files: dict[str, str]) -> list[str]:
    return [a.format(**files) for a in template]


@pytest.mark.parametrize(("args", "match"), CASES)
def test_bad_command_line(files, args, match):
    result = runner.invoke(app, _args(args, files))
    lines = result.stderr.splitlines()
    assert result.exit_code == 2, result.output
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output
    assert re.search(match, lines[0]), lines[0]


def test_no_work_leaves_nothing_behind(files):
    folder = Path(files["folder"])
    assert sorted(p.name for p in folder.iterdir()) == []


# fmt: off
READ_ONLY = [
    case("cli", "read-only-out-simulate", ["simulate", "h1-setpoint", "--out", "{ro}"], r"out: the folder .*read-only\d* is not writable"),
    case("cli", "read-only-out-reproduce", ["reproduce", "--out", "{ro}/report"], r"out: .*report: the folder .*read-only\d* is not writable"),
    case("cli", "read-only-out-bench", ["bench", "--out", "{ro}"], r"out: the folder .*read-only\d* is not writable"),
    case("cli", "read-only-out-animate", ["animate", "{run}", "--out", "{ro}/m.mp4"], r"out: .*m\.mp4: the folder .*read-only\d* is not writable"),
]
# fmt: on

_READ_ONLY_RUN = """
import json, sys
from typer.testing import CliRunner
from trirotor.cli import app
runner = CliRunner()
print(json.dumps([[r.exit_code, r.stderr] for r in (runner.invoke(app, a) for a in json.loads(sys.argv[1]))]))
"""


@pytest.fixture(scope="module")
def read_only(files, tmp_path_factory) -> dict[str, tuple[int, str]]:
    """The READ_ONLY cases run in one process without the power to write into a 0555 folder
    (root keeps CAP_DAC_OVERRIDE otherwise; setpriv drops it)."""
    ro = tmp_path_factory.mktemp("read-only")
    ro.chmod(0o555)
    names = {**files, "ro": str(ro)}
    cases = [_args(p.values[0], names) for p in READ_ONLY]
    command = [sys.executable, "-c", _READ_ONLY_RUN, json.dumps(cases)]
    if os.geteuid() == 0:
        assert shutil.which("setpriv"), (
            "root writes into a 0555 folder: util-linux's setpriv is needed"
        )
        command = ["setpriv", "--bounding-set", "-dac_override,-dac_read_search", "--", *command]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT)])}
    done = subprocess.run(command, capture_output=True, text=True, env=env, timeout=120, check=True)
    results = json.loads(done.stdout.splitlines()[-1])
    return {p.id: tuple(r) for p, r in zip(READ_ONLY, results, strict=True)}


@pytest.mark.xdist_group("read-only")  # one worker runs the cases' one process (8 s)
@pytest.mark.parametrize(("args", "match"), READ_ONLY)
def test_read_only_output_is_refused_before_the_work(read_only, request, args, match):
    code, stderr = read_only[request.node.callspec.id]
    assert code == 2 and len(stderr.splitlines()) == 1, stderr
    assert re.search(match, stderr), stderr


def test_a_warning_is_one_line_and_the_command_goes_on(files):
    result = runner.invoke(app, ["model", files["k0"], "--json"])
    assert result.exit_code == 0, result.output
    assert result.stderr.splitlines() == [
        "warning: airframe 'paper': the thrust/moment map has rank 2 for 3 rotors: rotor 1 has "
        "zero thrust coefficient and adds no thrust"
    ]


def _boom(spec):
    raise RuntimeError("boom: an internal error")


def test_internal_error_exits_1_with_a_hint(monkeypatch):
    monkeypatch.setattr("trirotor.cli.analysis.resolve_airframe", _boom)
    result = runner.invoke(app, ["model", "paper"])
    assert result.exit_code == 1
    assert result.stderr.splitlines() == [
        "internal error: RuntimeError: boom: an internal error (rerun with `trirotor --debug "
        "...` or TRIROTOR_DEBUG=1 for the traceback)"
    ]
    debug = runner.invoke(app, ["--debug", "model", "paper"])
    assert isinstance(debug.exception, RuntimeError) and debug.exit_code == 1
    monkeypatch.setenv("TRIROTOR_DEBUG", "1")
    env = runner.invoke(app, ["model", "paper"])
    assert isinstance(env.exception, RuntimeError)


def test_debug_flag_prints_the_traceback_in_a_real_process():
    code = (
        "import sys, trirotor.cli as c, trirotor.cli.analysis as a\n"
        "def boom(spec): raise RuntimeError('boom')\n"
        "a.resolve_airframe = boom\n"
        "c.app(sys.argv[1:])\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT)])}
    env.pop("TRIROTOR_DEBUG", None)
    plain = subprocess.run(
        [sys.executable, "-c", code, "model", "paper"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert plain.returncode == 1 and "Traceback" not in plain.stderr
    assert plain.stderr.strip().startswith("internal error: RuntimeError: boom (rerun with")
    debug = subprocess.run(
        [sys.executable, "-c", code, "--debug", "model", "paper"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert debug.returncode == 1 and "RuntimeError: boom" in debug.stderr
    assert "Traceback" in debug.stderr or "─" in debug.stderr  # rich or plain traceback
