"""viewer.html in a real headless browser (Debian's chromium), network off."""
import io
import time

import numpy as np
import pytest
from PIL import Image

import maps
from sim.views.browser import find_browser, offline_chromium, open_viewer
from sim.views.viewer import write_viewer

pytestmark = pytest.mark.skipif(find_browser() is None,
                                reason="chromium / chromium-driver not installed (scripts/setup.sh installs them as root)")


@pytest.fixture(scope="module")
def _chromium():
    """One browser for the module: starting chromium is most of a viewer test's time."""
    with offline_chromium() as driver:
        yield driver


@pytest.fixture
def chromium(_chromium):
    """The module's browser on a blank page, its console log drained (each test reads its own)."""
    _chromium.get("about:blank")
    _chromium.get_log("browser")
    return _chromium


def _viewer(tmp_path, name="room"):
    m = maps.load_map(name)
    start, goal = maps.scenario(name)
    mid = (start + goal) / 2 + np.array([0.0, 0.0, 0.5])
    times = np.linspace(0, 4, 401)
    s = times / 4
    positions = np.where(s[:, None] < 0.5, start + (mid - start) * (2 * s[:, None]),
                         mid + (goal - mid) * (2 * s[:, None] - 1))
    path = tmp_path / "viewer.html"
    write_viewer(path, m, np.array([start, mid, goal]), times, positions, start, goal, f"{name} test")
    return path


def _png(driver) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB")).astype(int)


def _slide_to_the_end(driver, path):
    """Open the viewer at ``path``, then move its time slider to the end: the screenshots and
    time readouts (first, readout first, last, readout last)."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    open_viewer(driver, path)
    time.sleep(1.0)
    first = _png(driver)
    readout0 = driver.find_element(By.ID, "readout").text
    slider = driver.find_element(By.ID, "time")
    slider.click()
    slider.send_keys(Keys.END)
    time.sleep(1.0)
    return first, readout0, _png(driver), driver.find_element(By.ID, "readout").text


@pytest.mark.slow
def test_viewer_opens_offline_draws_the_scene_and_the_slider_moves_the_robot(tmp_path, chromium):
    path = _viewer(tmp_path)
    html = path.read_text()
    assert "<script src=" not in html and "<link " not in html   # everything inline
    driver = chromium
    first, readout0, last, readout1 = _slide_to_the_end(driver, path)
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors
    assert readout0.startswith("t = 0.00 s") and readout1.startswith("t = 4.00 s"), (readout0, readout1)
    # not blank, and the scene is there: the room's (grey) boxes cover much of the white page
    assert first.std() > 20
    assert (first.max(axis=2) < 200).sum() > 50_000
    # the robot (pure red marker) moved: red pixels appear in different places
    def red(img):
        return (img[:, :, 0] > 200) & (img[:, :, 1] < 60) & (img[:, :, 2] < 60)
    r0, r1 = red(first), red(last)
    assert r0.sum() > 10 and r1.sum() > 10
    c0 = np.argwhere(r0).mean(axis=0)
    c1 = np.argwhere(r1).mean(axis=0)
    assert np.linalg.norm(c0 - c1) > 20
    assert (np.abs(first - last).sum(axis=2) > 60).sum() > 50


@pytest.mark.slow
def test_play_button_advances_the_time(tmp_path, chromium):
    from selenium.webdriver.common.by import By

    path = _viewer(tmp_path, "single_cube")
    driver = chromium
    open_viewer(driver, path)
    driver.find_element(By.ID, "play").click()
    time.sleep(1.5)
    value = int(driver.find_element(By.ID, "time").get_attribute("value"))
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors
    assert value > 10


@pytest.mark.slow
@pytest.mark.parametrize("name", ["<!--<script>", "</script><b>x", "x$\\foo$ & 'q' \"r\""])
def test_a_hostile_map_name_still_draws(tmp_path, name, chromium):
    from selenium.webdriver.common.by import By

    m = maps.load_map("single_cube")     # the name is the point, not the boxes
    start, goal = maps.scenario("single_cube")
    import dataclasses
    m = dataclasses.replace(m, name=name)
    times = np.linspace(0, 1, 11)
    positions = start + (goal - start) * times[:, None]
    path = tmp_path / "viewer.html"
    write_viewer(path, m, np.array([start, goal]), times, positions, start, goal, f"{name}: test")
    driver = chromium
    open_viewer(driver, path)
    time.sleep(0.5)
    readout = driver.find_element(By.ID, "readout").text
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    title = driver.title
    assert not errors, errors
    assert readout.startswith("t = 0.00 s") and title == f"{name}: test"


def test_a_dollar_in_a_plot_title_is_text(tmp_path):
    from sim.views.plot import plot_map

    m = maps.load_map("single_cube")
    plot_map(m, {"path": np.array(maps.scenario("single_cube"))}, tmp_path / "p.png", title="x$\\foo$.txt: 1 m")
    assert (tmp_path / "p.png").stat().st_size > 1000


@pytest.mark.slow
def test_a_flight_viewer_moves_the_vehicle_with_the_slider(tmp_path, chromium):
    """The flown quadrotor (arms and rotor discs at its attitude) is one trace restyled per sample."""
    from cli import run_sim

    out = tmp_path / "o"
    assert run_sim("--map", "single_cube", "--robot", "quadrotor", "--video", "gif", "--out", out).returncode == 0
    driver = chromium
    first, _, last, readout = _slide_to_the_end(driver, out / "viewer.html")
    vehicle = driver.execute_script(
        "var gd = document.getElementById('scene');"
        "var t = gd.data.filter(function (d) { return d.name === 'vehicle'; })[0];"
        "return t ? t.x.filter(function (v) { return v !== null; }).length : -1;")
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors
    assert vehicle > 40                                   # two arms and four 17-point rotor rings
    assert readout.startswith("t = ") and "of" in readout
    assert (np.abs(first - last).sum(axis=2) > 60).sum() > 50
