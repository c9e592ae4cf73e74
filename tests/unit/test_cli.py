"""The `trirotor model` command."""

from __future__ import annotations

import json
import shutil
import subprocess

from typer.testing import CliRunner

from trirotor import airframe_from_toml, preset, save_airframe
from trirotor.cli import app

runner = CliRunner()


def test_model_json_parses_and_round_trips_the_airframe():
    result = runner.invoke(app, ["model", "paper", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["euler_states"][12:] == ["Omega_1", "Omega_2", "Omega_3"]
    assert len(data["quaternion_states"]) == 16 and len(data["euler_states"]) == 15
    assert data["model"] == {"reaction": "physical", "rotor_drag": "absolute"}
    import tomli_w

    assert (
        airframe_from_toml(tomli_w.dumps(data["airframe"])).to_dict() == preset("paper").to_dict()
    )


def test_model_table_latex_and_file(tmp_path):
    result = runner.invoke(app, ["model", "paper", "--latex", "--reaction", "paper"])
    assert result.exit_code == 0, result.output
    assert "kg m^2" in result.stdout and "N m s" in result.stdout
    assert "\\begin{align*}" in result.stdout and "\\tau_{1}" in result.stdout
    path = save_airframe(preset("hexarotor"), tmp_path / "hexa.toml")
    result = runner.invoke(app, ["model", str(path), "--json"])
    assert result.exit_code == 0
    assert len(json.loads(result.stdout)["euler_states"]) == 18


def test_model_reports_bad_input(tmp_path):
    result = runner.invoke(app, ["model", "octocopter"])
    assert result.exit_code == 2
    assert "neither a preset" in result.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("mass = 0.1\n")
    result = runner.invoke(app, ["model", str(bad)])
    assert result.exit_code == 2
    assert "missing key(s)" in result.stderr


def test_console_script_is_installed():
    exe = shutil.which("trirotor")
    assert exe is not None
    out = subprocess.run(
        [exe, "model", "quadrotor", "--json"], capture_output=True, text=True, check=True
    )
    assert json.loads(out.stdout)["inputs"] == ["tau_1", "tau_2", "tau_3", "tau_4"]
