"""Headless Chromium for the console's browser tests (Selenium, Debian's
chromium and chromedriver), and the page gestures the tests use.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import REPO
from tests.conftest import wait_until as poll_until

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
ARTIFACTS = REPO / "build" / "test-artifacts" / "console"

needs_chromium = pytest.mark.skipif(
    not (CHROMIUM.exists() and CHROMEDRIVER.exists()),
    reason="needs Debian's chromium and chromium-driver "
    "(apt-get install chromium chromium-driver)",
)


def chromium(profile: Path):
    """A headless Chromium that keeps its console log; the caller quits it."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        "--window-size=1200,800",
        f"--user-data-dir={profile}",
    ):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(
        service=Service(executable_path=str(CHROMEDRIVER)), options=options
    )


def console_errors(driver) -> list:
    """SEVERE entries of the browser's console log and the page's own errors."""
    logged = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    return logged + driver.execute_script("return consoleState.errors")


def wait_until(driver, script: str, timeout_s: float = 15.0):
    """The first truthy value of ``script`` in the page, polled."""
    return poll_until(
        f"the page to satisfy: {script}",
        lambda: driver.execute_script(script),
        timeout_s,
        poll_s=0.1,
    )


def painted(driver) -> None:
    """Until the page has drawn what it was asked to draw (``requestDraw``
    draws at the next animation frame): two animation frames from now."""
    driver.execute_async_script(
        "const done = arguments[arguments.length - 1];"
        "requestAnimationFrame(() => requestAnimationFrame(done));"
    )


def screen_of(driver, x: float, y: float) -> tuple[float, float]:
    """The canvas pixel where the world point (x, y) is drawn."""
    sx, sy = driver.execute_script(
        "return consoleView.toScreen(arguments[0], arguments[1])", x, y
    )
    return sx, sy


def world_of(driver, sx: float, sy: float) -> tuple[float, float]:
    """The world point drawn at canvas pixel (sx, sy)."""
    x, y = driver.execute_script(
        "return consoleView.toWorld(arguments[0], arguments[1])", sx, sy
    )
    return x, y


def drag(driver, start: tuple[float, float], by: tuple[float, float]) -> None:
    """Press at canvas pixel ``start``, move by ``by`` pixels, release."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    canvas = driver.find_element(By.ID, "view")
    width, height = canvas.size["width"], canvas.size["height"]
    dx, dy = start[0] - width / 2, start[1] - height / 2
    (
        ActionChains(driver)
        .move_to_element_with_offset(canvas, int(dx), int(dy))
        .click_and_hold()
        .move_by_offset(int(by[0] / 2), int(by[1] / 2))
        .move_by_offset(int(by[0] / 2), int(by[1] / 2))
        .release()
        .perform()
    )


def screenshot(driver, name: str):
    """Save the page as ARTIFACTS/``name``.png; its pixels as an (H, W, 3) int array."""
    import numpy as np
    from PIL import Image

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    driver.save_screenshot(str(path))
    return np.asarray(Image.open(path).convert("RGB")).astype(int)
