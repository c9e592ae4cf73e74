"""The viewer's page: self-contained, small, decimated onto the jumps; `trirotor view` and its
errors. Hand-made trajectories only (the browser test is tests/integration/test_viewer.py)."""

from __future__ import annotations

import dataclasses
import html
import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import trirotor as tr
from tests.unit.test_plots import synthetic
from trirotor.cli import app
from trirotor.reproduce.render import render_html
from trirotor.trajectory import Trajectory
from trirotor.viz import viewer
from trirotor.viz.viewer import MAX_SAMPLES, decimate, view

runner = CliRunner()
VENDOR = Path(viewer.__file__).with_name("web") / "vendor"


def switched_run(duration: float = 100.0, dt: float = 1e-3, switch: float = 50.0) -> Trajectory:
    """A hover that moves to [20, 25, 30] after a target switch, saved every dt (RK4's grid)."""
    t = np.linspace(0.0, duration, round(duration / dt) + 1)
    after = np.clip((t - switch) / 20.0, 0.0, 1.0)[:, None]
    target = np.where(t[:, None] < switch, 0.0, [20.0, 25.0, 30.0])
    x = np.zeros((len(t), 16))
    x[:, 0:3] = after * [20.0, 25.0, 30.0] + 0.1 * np.sin(t)[:, None]
    half = 0.05 * np.sin(0.3 * t)
    x[:, 6], x[:, 7] = np.cos(half), np.sin(half)
    x[:, 13:] = 1942.0 + 50.0 * np.sin(t)[:, None]
    return Trajectory(
        t=t, x=x, u=np.full((len(t), 3), 3.5e-3), output=x[:, 0:3] - target, reference=target,
        status="completed", message="completed at t = 100.0000 s",
        settings={"airframe": "paper", "scenario": "move", "jump_times": [switch]},
    )  # fmt: skip


def page_data(page: str) -> list[dict]:
    """The JSON of every viewer block of a page."""
    blocks = re.findall(r'<script type="application/json" data-viewer="[^"]+">(.*?)</script>', page)
    return [json.loads(b.replace("<\\/", "</")) for b in blocks]


def test_decimation_keeps_the_ends_and_both_sides_of_each_jump():
    t = np.linspace(0.0, 100.0, 100_001)
    keep = decimate(t, [50.0, 33.33337], max_samples=1000)
    kept = t[keep]
    assert kept[0] == 0.0 and kept[-1] == 100.0
    assert 950 <= len(keep) <= 1005 and np.all(np.diff(keep) > 0)
    assert 50.0 in kept and t[49_999] in kept  # on the grid: the jump itself and the step before
    i = int(np.searchsorted(t, 33.33337))
    assert t[i] in kept and t[i - 1] in kept and t[i - 1] < 33.33337 <= t[i]
    assert len(decimate(t[:50], [], max_samples=1000)) == 50  # short runs keep every sample


def test_viewer_of_a_100_s_run_is_under_5_mb_and_lands_on_the_switch(tmp_path):
    run = switched_run()
    path = view(run).save(tmp_path / "view.html")
    size = path.stat().st_size
    assert size < 5e6, f"{size / 1e6:.2f} MB"
    (data,) = page_data(path.read_text())
    t = np.array(data["runs"][0]["t"])
    assert len(t) <= MAX_SAMPLES + 3
    assert 50.0 in t and 49.999 in t and t[-1] == 100.0
    assert data["runs"][0]["jumps"] == [50.0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["view.html"]  # no temporary left


def test_page_is_self_contained_with_the_libraries_once():
    a, b = switched_run(duration=10.0, dt=0.01, switch=5.0), synthetic()
    page = view([a, b], names=["move", "move"]).html()
    assert page.count((VENDOR / "vendor.min.js").read_text()) == 1
    assert "window.trirotorViewers" in page
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=", page), "an external resource"
    (data,) = page_data(page)
    assert [r["name"] for r in data["runs"]] == ["move", "move (2)"]
    first = data["runs"][0]
    assert len(first["airframe"]["positions"]) == 9 and first["airframe"]["name"] == "paper"
    thrust = np.array(first["thrust"]).reshape(-1, 3)
    k = np.asarray(tr.preset("paper").thrust_coefficients)
    np.testing.assert_allclose(thrust[0], k * 1942.0**2, rtol=1e-3)
    tilt = np.array(first["tilt"])
    n = viewer.thrust_axis(tr.preset("paper"))
    assert tilt[0] == pytest.approx(np.degrees(np.arccos(n[2])), rel=1e-3)  # a level body


def test_tilt_is_that_of_the_thrust_axis():
    """A quadrotor's thrust axis is body z; rolled by 0.3 rad it is tilted by 0.3 rad."""
    quad = tr.preset("quadrotor")
    np.testing.assert_allclose(viewer.thrust_axis(quad), [0.0, 0.0, 1.0], atol=1e-12)
    run = synthetic(n=3)
    x = np.zeros((3, 17))
    x[:, 6], x[:, 7] = np.cos(0.15), np.sin(0.15)
    rolled = dataclasses.replace(run, x=x, u=np.zeros((3, 4)))
    (data,) = view(rolled, airframes=quad).runs
    np.testing.assert_allclose(data["tilt"], np.degrees(0.3), rtol=1e-4)


def test_licences_and_exact_versions_are_vendored():
    for name in ("LICENSE.three.txt", "LICENSE.uplot.txt"):
        assert "MIT License" in (VENDOR / name).read_text()
    versions = json.loads((VENDOR / "package.json").read_text())
    pins = {**versions["dependencies"], **versions["devDependencies"]}
    assert set(pins) == {"three", "uplot", "esbuild"}
    assert all(re.fullmatch(r"\d+\.\d+\.\d+", v) for v in pins.values()), pins


def test_python_view_and_jupyter(tmp_path):
    v = tr.view(synthetic())
    assert v.runs[0]["name"] == "run 1" and v.title == "trirotor viewer: run 1"
    frame = v._repr_html_()
    assert frame.startswith('<iframe srcdoc="')
    assert html.unescape(frame.split('srcdoc="')[1].split('" style=')[0]) == v.html()
    with pytest.raises(ValueError, match="4 rotors, the trajectory 3"):
        tr.view(synthetic(), airframes=tr.preset("quadrotor"))
    with pytest.raises(ValueError, match="no trajectory"):
        tr.view([])


def test_report_embeds_one_viewer_per_scenario_and_the_libraries_once(tmp_path):
    runs = {"h2-spiral": switched_run(10.0, 0.01, 5.0), "relaxed-hover-move": synthetic()}
    page = render_html(tmp_path / "report.html", [], "quick", tmp_path, runs).read_text()
    assert [d["runs"][0]["name"] for d in page_data(page)] == list(runs)
    assert page.count((VENDOR / "vendor.min.js").read_text()) == 1
    assert 'id="viewer-h2-spiral"' in page and 'id="viewer-relaxed-hover-move"' in page


def test_cli_view_overlays_runs(tmp_path):
    a = switched_run(10.0, 0.01, 5.0).save(tmp_path / "h2-spiral.nc")
    b = synthetic().save(tmp_path / "relaxed-hover-move.nc")
    result = runner.invoke(app, ["view", str(a), str(b), "--out", str(tmp_path / "v.html")])
    assert result.exit_code == 0, result.output
    (data,) = page_data((tmp_path / "v.html").read_text())
    assert [r["name"] for r in data["runs"]] == ["h2-spiral", "relaxed-hover-move"]


def test_cli_view_bad_input_is_one_line_and_exit_2(tmp_path):
    good = synthetic().save(tmp_path / "run.nc")
    (tmp_path / "notes.nc").write_text("not NetCDF")
    cases = {
        "absent.nc does not exist": [str(tmp_path / "absent.nc")],
        "notes.nc is not a NetCDF": [str(tmp_path / "notes.nc")],
        "folder": [str(good), "--out", str(tmp_path / "missing" / "v.html")],
        "is a folder": [str(good), "--out", str(tmp_path)],
        # /sys refuses new files, even to root (who ignores a read-only mode bit)
        "not writable": [str(good), "--out", "/sys/v.html"],
        # the output is checked before any input is read
        "does not exist": [str(tmp_path / "absent.nc"), "--out", str(tmp_path / "no" / "v.html")],
        "4 rotors": [str(good), "--airframe", "quadrotor", "--out", str(tmp_path / "q.html")],
    }
    for expected, args in cases.items():
        result = runner.invoke(app, ["view", *args])
        assert result.exit_code == 2, (expected, result.output)
        assert expected in result.stderr and result.stderr.count("\n") == 1, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.nc", "run.nc"]


def test_view_keeps_each_run_s_own_airframe():
    stable = dataclasses.replace(synthetic(), settings={"airframe": "stable"})
    v = view([synthetic(), stable])
    assert [r["airframe"]["name"] for r in v.runs] == ["paper", "stable"]
