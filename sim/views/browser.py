"""Headless Chromium (Debian's ``chromium`` and ``chromium-driver``) driven by selenium, with
the network switched off: for the viewer's browser tests and the README screenshot.

No browser or driver is downloaded: the system ``chromedriver`` is used, or none is found.
"""
from __future__ import annotations

import shutil
from contextlib import contextmanager
from pathlib import Path

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
DRIVER_NAMES = ("chromedriver", "chromium-driver")


def find_browser() -> tuple[str, str] | None:
    """(browser, driver) executables, or None when either is missing."""
    browser = next((p for p in map(shutil.which, CHROMIUM_NAMES) if p), None)
    driver = next((p for p in map(shutil.which, DRIVER_NAMES) if p), None)
    if browser is None and Path("/usr/bin/chromium").exists():
        browser = "/usr/bin/chromium"
    if driver is None and Path("/usr/bin/chromedriver").exists():
        driver = "/usr/bin/chromedriver"
    return (browser, driver) if browser and driver else None


@contextmanager
def offline_chromium(width: int = 1200, height: int = 900):
    """A selenium Chrome driver: headless, WebGL through SwiftShader, the network offline."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    found = find_browser()
    if found is None:
        raise RuntimeError("chromium and chromium-driver are not installed (apt-get install chromium chromium-driver)")
    browser, driver_path = found
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for arg in ("--headless=new", "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--no-sandbox",
                "--disable-dev-shm-usage", f"--window-size={width},{height}", "--proxy-server=http://127.0.0.1:9",
                "--proxy-bypass-list=<-loopback>", "--allow-file-access-from-files"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=opts)
    try:
        driver.execute_cdp_cmd("Network.enable", {})
        driver.execute_cdp_cmd("Network.emulateNetworkConditions",
                               {"offline": True, "latency": 0, "downloadThroughput": 0, "uploadThroughput": 0})
        yield driver
    finally:
        driver.quit()


def open_viewer(driver, path: Path, timeout_s: float = 60.0) -> None:
    """Load a viewer.html and wait until plotly has drawn it and the readout is filled."""
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(Path(path).resolve().as_uri())
    WebDriverWait(driver, timeout_s).until(
        lambda d: d.execute_script("var r = document.getElementById('readout');"
                                   "return !!(r && r.textContent && document.querySelector('#scene canvas'));"))


def screenshot(driver, out: Path) -> None:
    """Save a PNG of the page."""
    Path(out).write_bytes(driver.get_screenshot_as_png())
