"""`trirotor reproduce --quick`: every file, the claims in analysis.json, the movie, and the
report opened in a real browser (headless Chromium through Selenium)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import zarr
from typer.testing import CliRunner

from tests.unit.test_animation import decode_mp4
from trirotor.cli import app
from trirotor.reproduce.figures import FIGURE_DPI
from trirotor.reproduce.render import SECTIONS
from trirotor.sweeps import open_sweep
from trirotor.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"

# Figure name -> size in inches, as drawn by trirotor.viz.plots and the basin figure.
FIGURES = {
    "fig3_spiral_3d": (7.5, 6.5),
    "fig4_spiral": (9, 10),
    "fig5_circle": (9, 10),
    "fig6_circle_3d": (7.5, 6.5),
    "h1_paper_airframe": (9, 10),
    "relaxed_hover_move": (9, 10),
    "relaxed_hover_move_3d": (7.5, 6.5),
    "stabilized_oz_move": (9, 10),
    "zero_dynamics_map": (7, 5.5),
    "singular_values": (10, 4.5),
    "basins_h1_h2": (10, 9.2),
}
TRAJECTORIES = (
    "h1-setpoint",
    "h1-paper-airframe",
    "h2-spiral",
    "h3-circle",
    "relaxed-hover-move",
    "stabilized-oz-move",
)
CLAIMS = (
    "states",
    "relative-degree-structure",
    "reaction-torque",
    "eq25",
    "eq26",
    "eq29-omega",
    "eq29-yaw-rate",
    "theorem1",
    "theorem2",
    "eq30",
    "zero-dynamics",
    "h1-attitude",
    "h2-upright",
    "h3-circle",
    "relaxed-hover",
    "stabilized-output-zeroing",
)
VERDICTS = {"confirmed", "refuted", "holds only for some parameters"}
# The basin maps' sweep stores (roll x pitch, 4 x 4 in --quick).
STORES = tuple(f"data/basin-{o}-{a}.zarr" for o in ("h1", "h2") for a in ("stable", "paper"))

# Every test here reads the one `trirotor reproduce --quick` run of the report fixture (minutes).
# One worker runs the module (xdist_group), so its module fixture runs once.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("reproduce")]


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reproduce") / "report"
    result = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def analysis(report) -> dict:
    return json.loads((report / "analysis.json").read_text())


def test_every_file_is_written(report):
    names = {p.relative_to(report).as_posix() for p in report.rglob("*") if p.is_file()}
    names = {n for n in names if not n.startswith(tuple(f"{s}/" for s in STORES))}
    expected = {"report.html", "report.md", "analysis.json", "movie.mp4"}
    expected |= {f"figures/{f}.{ext}" for f in FIGURES for ext in ("png", "svg")}
    expected |= {f"data/{t}.nc" for t in TRAJECTORIES}
    assert names == expected
    assert not list(report.parent.glob(".report.*")), "the temporary folder was left behind"


def test_figures_are_real_images_of_the_expected_size(report):
    for name, (w, h) in FIGURES.items():
        image = matplotlib.image.imread(report / "figures" / f"{name}.png")
        assert image.shape[:2] == (round(h * FIGURE_DPI), round(w * FIGURE_DPI)), name
        assert np.ptp(image[..., :3]) > 0.5, f"{name} is blank"
        assert (report / "figures" / f"{name}.svg").read_text().lstrip().startswith("<?xml")


def test_the_basin_maps_are_complete_sweep_stores(report, analysis):
    """Each h1 / h2 basin map is a sweep's store in data/, and the claims read its outcome."""
    data = {c["id"]: c["data"] for c in analysis["claims"]}
    for path in STORES:
        ds = open_sweep(report / path)
        assert dict(ds.sizes) == {"roll_deg": 4, "pitch_deg": 4}, path
        assert np.asarray(zarr.open_group(str(report / path))["progress/done"]).all()
        output, airframe = path.removeprefix("data/basin-").removesuffix(".zarr").split("-")
        claim = data["h1-attitude" if output == "h1" else "h2-upright"][airframe]
        assert claim["runs"] == 16
        assert claim["upright_fraction"] == float((ds.outcome == 0).mean())


def test_trajectories_load_back(report):
    for name in TRAJECTORIES:
        traj = Trajectory.load(report / "data" / f"{name}.nc")
        assert traj.x.shape[1] == 16 and len(traj.t) > 1, name


def test_analysis_json_holds_every_claim_with_a_verdict(analysis):
    claims = analysis["claims"]
    assert [c["id"] for c in claims] == list(CLAIMS)
    for c in claims:
        assert c["verdict"] in VERDICTS, c
        assert c["evidence"] in SECTIONS, c
        assert c["statement"] and c["computed"], c


def test_budget_independent_verdicts(analysis):
    """Claims decided by analysis alone (not by run length) get the same verdict in --quick as
    in the full run; these are the values the full run computes (README table)."""
    verdict = {c["id"]: c["verdict"] for c in analysis["claims"]}
    assert verdict["states"] == "confirmed"
    assert verdict["relative-degree-structure"] == "confirmed"
    assert verdict["reaction-torque"] == "refuted"
    assert verdict["eq25"] == "confirmed"
    assert verdict["eq26"] == "holds only for some parameters"
    assert verdict["eq29-omega"] == "confirmed"
    assert verdict["eq29-yaw-rate"] == "refuted"
    assert verdict["theorem1"] == "confirmed"
    assert verdict["eq30"] == "confirmed"
    assert verdict["zero-dynamics"] == "confirmed"


def test_movie_decodes(report):
    frames = decode_mp4(report / "movie.mp4")
    assert frames.shape[1:] == (480, 640, 3)
    assert len(frames) >= 25  # at least one second at 25 fps


def test_report_markdown_has_the_table_and_every_section(report, analysis):
    text = (report / "report.md").read_text()
    for c in analysis["claims"]:
        assert c["statement"].replace("|", "\\|") in text
    for anchor in SECTIONS:
        assert f'<a id="{anchor}"></a>' in text


def test_rotor_failure_section_in_both_reports(report):
    """The rotor-failure section holds, per preset, one row per single failure (the quick
    budget's sets) in report.md and report.html; the quadrotor's rows are analyze_failure's for
    the same sets, computed again here (the other presets' analyses are tested in
    test_failure.py), and it recovers by spinning once the opposite rotor is stopped (Mueller
    and D'Andrea); the paper preset keeps no hover, the hexarotor a spinning one
    (docs/failure.md)."""
    from trirotor import EulerModel, preset
    from trirotor.analysis.failure import analyze_failure
    from trirotor.reproduce.evidence_types import FailureTable
    from trirotor.reproduce.failures import FAILURE_PRESETS
    from trirotor.reproduce.render import FAILURE_COLUMNS, failure_rows

    text = (report / "report.md").read_text()
    page = (report / "report.html").read_text()
    section = text.split('<a id="failure"></a>')[1]
    verdicts = {}
    for name in FAILURE_PRESETS:
        n = preset(name).n_rotors
        block = section.split(f"**{name}**")[1].split("\n\n")[1].splitlines()[2:]
        cells = [[c.strip() for c in line.strip("|").split(" | ")] for line in block]
        assert [c[0] for c in cells] == [str(i) for i in range(1, n + 1)]
        assert {len(c) for c in cells} == {len(FAILURE_COLUMNS)}
        html_table = page.split(f'id="failure-{name}"')[1].split("</table>")[0]
        assert html_table.count("<tr>") == n + 1
        verdicts[name] = {c[1] for c in cells}
        if name == "quadrotor":
            model = EulerModel(preset(name))
            table = FailureTable(name, tuple(analyze_failure(model, (i,)) for i in range(1, n + 1)))
            assert cells == [list(r) for r in failure_rows(table)]
            recoveries = [a.recovery for a in table.analyses]
            assert {r.flown is r.equilibrium for r in recoveries if r is not None} == {False}
    assert verdicts == {"paper": {"none"}, "quadrotor": {"none"}, "hexarotor": {"spinning hover"}}


def test_report_in_a_real_browser(report, analysis):
    """Headless Chromium opens report.html from disk: no console errors, every image loaded,
    every claim row present, a drawing viewer per trajectory. The screenshot is kept in
    test-artifacts/."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    chromium, driver_path = shutil.which("chromium"), shutil.which("chromedriver")
    assert chromium and driver_path, (
        "Debian's chromium and chromium-driver are needed (.ci/run installs them: "
        "apt-get install chromium chromium-driver)"
    )
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--window-size=1280,2000",
        "--enable-unsafe-swiftshader",
    ):  # fmt: skip  (the viewers' WebGL, in software)
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=options)
    try:
        driver.get((report / "report.html").as_uri())
        rows = driver.find_elements(By.CSS_SELECTOR, "#claims-table tbody tr.claim")
        assert len(rows) == len(analysis["claims"])
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth]);"
        )
        expected = [n for _, (_, _, names) in SECTIONS.items() for n in names]
        assert [i[0] for i in images] == expected
        assert all(complete and width > 0 for _, complete, width in images), images
        viewers = driver.execute_script(
            "return window.trirotorViewers.map(v => [v.state().runs[0].name, v.state().webgl]);"
        )
        assert viewers == [[name, True] for name in TRAJECTORIES]
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert errors == []
        ARTIFACTS.mkdir(exist_ok=True)
        assert driver.save_screenshot(str(ARTIFACTS / "report.png"))
    finally:
        driver.quit()


def _load_example(name: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_update_readme_rewrites_the_table_and_copies_the_report(report, tmp_path):
    module = _load_example("update_readme")
    full = tmp_path / "report"
    shutil.copytree(report, full)
    with pytest.raises(ValueError, match="--quick report"):
        module.main(full, tmp_path / "README.md", tmp_path / "docs")
    data = json.loads((full / "analysis.json").read_text())
    data["budget"] = "full"
    (full / "analysis.json").write_text(json.dumps(data))
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{module.BEGIN}\nold table\n{module.END}\noutro\n")
    module.main(full, readme, tmp_path / "docs")
    text = readme.read_text()
    assert "old table" not in text and text.startswith("intro\n") and text.endswith("outro\n")
    assert text.count("| **") == len(CLAIMS)
    assert (tmp_path / "docs" / "report.md").exists()
    assert {p.stem for p in (tmp_path / "docs" / "figures").glob("*.png")} == set(FIGURES)


def test_readme_claims_table_is_the_current_code_s(analysis):
    """The README quotes a full run: same claims (paper reference, statement, evidence) in the
    same order as the code produces now; regenerate with examples/update_readme.py."""
    module = _load_example("update_readme")
    text = (ROOT / "README.md").read_text()
    table = text.split(module.BEGIN)[1].split(module.END)[0].strip().splitlines()[2:]
    cells = [[c.strip() for c in row.strip("|").split(" | ")] for row in table]
    assert [(c[0], c[1].replace("\\|", "|")) for c in cells] == [
        (c["where"], c["statement"]) for c in analysis["claims"]
    ]
    assert all(c[3].strip("*") in VERDICTS for c in cells)
