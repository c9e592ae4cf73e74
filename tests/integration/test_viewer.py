"""The viewer in a real browser: headless Chromium opens `trirotor view` of h2-spiral and
relaxed-hover-move overlaid (4 s runs of the numba backend, whose kernels the session's other
numba tests share) from disk, draws the 3D scene, follows the scrubber and plays."""

from __future__ import annotations

import io
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

import trirotor as tr
from trirotor.cli import app
from trirotor.scenarios import load_scenario

ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"
SCENARIOS = ("h2-spiral", "relaxed-hover-move")
SWITCH = 2.0
"""The target switch of both runs (moved from 50 s into the 4 s run)."""


@pytest.fixture(scope="module")
def runs(kernel_cache) -> list[tr.Trajectory]:
    overrides = {"duration": 4.0, "saveat": 81, "reference.switch.time": SWITCH}
    return [load_scenario(n).with_overrides(overrides).run(backend="numba") for n in SCENARIOS]


@pytest.fixture(scope="module")
def page(runs, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("viewer")
    paths = [str(r.save(folder / f"{name}.nc")) for name, r in zip(SCENARIOS, runs, strict=True)]
    result = CliRunner().invoke(app, ["view", *paths, "--out", str(folder / "view.html")])
    assert result.exit_code == 0, result.output
    return folder / "view.html"


def test_the_cli_and_python_write_the_same_page(runs, page):
    viewer = tr.view(runs)
    assert viewer.html() == page.read_text(encoding="utf-8")
    # both start at a hover, where the thrust axis (the plots' tilt) is vertical
    assert [r["tilt"][0] for r in viewer.runs] == pytest.approx([0.0, 0.0], abs=0.5)


@pytest.fixture
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    chromium, driver_path = shutil.which("chromium"), shutil.which("chromedriver")
    assert chromium and driver_path, (
        "Debian's chromium and chromium-driver are needed (tests/run installs them)"
    )
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    # WebGL without a GPU: ANGLE on SwiftShader, Chromium's software renderer
    for arg in ("--headless=new", "--no-sandbox", "--window-size=1280,1400", "--use-gl=angle",
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader"):  # fmt: skip
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=options)
    yield driver
    driver.quit()


def _state(driver) -> dict:
    return driver.execute_script("return window.trirotorViewer.state();")


def _wait(driver, condition, timeout: float = 5.0) -> dict:
    end = time.monotonic() + timeout
    while True:
        state = _state(driver)
        if condition(state) or time.monotonic() > end:
            return state
        time.sleep(0.05)


def _moved(a: dict, b: dict) -> list[float]:
    return [
        float(np.linalg.norm(np.subtract(p["position"], q["position"])))
        for p, q in zip(a["runs"], b["runs"], strict=True)
    ]


def test_viewer_in_a_real_browser(page, browser):
    """From disk (file://): the canvas draws, the scrubber moves the vehicles and the plot
    cursors, the switch button lands on the switch, play advances time, a click on a plot moves
    the time there, the follow camera follows, and the console stays free of errors. The
    screenshot goes to test-artifacts/."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import Select

    driver = browser
    driver.get(page.as_uri())
    start = _wait(driver, lambda s: s["frames"] > 0 and None not in s["cursors"])
    assert start["webgl"] and start["frames"] > 0 and start["t"] == 0.0
    assert [r["name"] for r in start["runs"]] == list(SCENARIOS)
    assert start["jumps"] == [SWITCH]

    canvas = driver.find_element(By.CSS_SELECTOR, ".trv-scene canvas")
    pixels = np.asarray(Image.open(io.BytesIO(canvas.screenshot_as_png)).convert("RGB"), float)
    drawn = np.abs(pixels - [250.0, 250.0, 250.0]).sum(axis=2) > 30  # not the background
    assert drawn.mean() > 0.01, f"{drawn.mean():.4f} of the canvas drawn"

    scrub = driver.find_element(By.CSS_SELECTOR, ".trv-scrub")
    scrub.send_keys(Keys.END)
    end = _wait(driver, lambda s: s["t"] > 0)
    assert end["t"] == pytest.approx(4.0) and end["index"] == end["times"] - 1
    assert min(_moved(start, end)) > 0.01, _moved(start, end)
    assert all(b > a for a, b in zip(start["cursors"], end["cursors"], strict=True))

    driver.find_element(By.CSS_SELECTOR, ".trv-jump").click()
    switch = _wait(driver, lambda s: s["t"] == SWITCH)
    assert switch["t"] == SWITCH  # the scrubber lands on the sample at the switch
    hover_move = switch["runs"][1]
    np.testing.assert_allclose(hover_move["target"], [20.0, 25.0, 30.0])  # the new target
    scrub.send_keys(Keys.ARROW_LEFT)
    before = _wait(driver, lambda s: s["t"] < SWITCH)
    np.testing.assert_allclose(before["runs"][1]["target"], [0.0, 0.0, 0.0], atol=1e-9)

    scrub.send_keys(Keys.HOME)
    _wait(driver, lambda s: s["t"] == 0.0)
    driver.find_element(By.CSS_SELECTOR, ".trv-play").click()
    playing = _wait(driver, lambda s: s["t"] > 0.3)
    assert playing["playing"] and playing["t"] > 0.3
    assert min(_moved(start, playing)) > 0.0
    driver.find_element(By.CSS_SELECTOR, ".trv-play").click()
    paused = _state(driver)
    time.sleep(0.3)
    assert not paused["playing"] and _state(driver)["t"] == paused["t"]

    plot = driver.find_element(By.CSS_SELECTOR, ".trv-plot .u-over")
    quarter = plot.size["width"] // 4
    ActionChains(driver).move_to_element_with_offset(plot, quarter, 0).click().perform()
    clicked = _wait(driver, lambda s: s["t"] != paused["t"])
    assert clicked["t"] == pytest.approx(3.0, abs=0.05)  # a quarter right of the 0-4 s centre

    Select(driver.find_element(By.CSS_SELECTOR, ".trv-follow")).select_by_index(1)
    followed = _wait(driver, lambda s: s["follow"] == 0)
    vehicle = np.array(followed["runs"][0]["position"])
    distance = np.linalg.norm(np.array(followed["camera"]) - vehicle)
    scrub.send_keys(Keys.END)
    later = _wait(driver, lambda s: s["t"] == 4.0)
    offset = np.array(later["camera"]) - np.array(later["runs"][0]["position"])
    assert np.linalg.norm(offset) == pytest.approx(distance, rel=1e-6)  # the camera came along

    ARTIFACTS.mkdir(exist_ok=True)
    assert driver.save_screenshot(str(ARTIFACTS / "viewer.png"))
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []
