"""`balloon view` in a real browser: headless Chromium (Selenium + chromedriver) against the
emulated camera playing a synthetic clip.

Skips, saying why, where Selenium, Chromium or chromedriver is missing
(``apt-get install chromium chromium-driver``; Selenium is in the ``test`` extra). With
``--update-golden`` (or when it is missing) the page's screenshot is saved to docs/view.png.
"""

from __future__ import annotations

import csv
import shutil
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from .viewclip import PATCH, REPO

SCREENSHOT = REPO / "docs" / "view.png"
MAX_SCREENSHOT_BYTES = 200_000


def _chrome():
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.skip("selenium is not installed (pip install -e '.[test]')")
    browser = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                    if shutil.which(n)), None)
    driver = shutil.which("chromedriver")
    if browser is None or driver is None:
        pytest.skip(f"no {'Chromium' if browser is None else 'chromedriver'} here: "
                    f"apt-get install chromium chromium-driver")
    options = webdriver.ChromeOptions()
    options.binary_location = browser
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1240,820", "--hide-scrollbars"):
        options.add_argument(arg)
    return webdriver.Chrome(service=Service(driver), options=options)


@pytest.fixture
def browser():
    drv = _chrome()
    drv.set_page_load_timeout(30)
    yield drv
    drv.quit()


def _wait(predicate, timeout: float = 20.0, what: str = "the page"):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value is not None and value is not False and (not isinstance(value, (int, str))
                                                          or value):
            return value
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def _shot(browser, element) -> np.ndarray:
    png = element.screenshot_as_png
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


def _frame_shown(browser) -> int:
    """The frame counter of the picture on the page (advances as frames arrive)."""
    return browser.execute_script("return frameNo")


def _drag(browser, img, rect_frame, zoom: int) -> None:
    """Drag over `rect_frame` (x0, y0, x1, y1 in frame pixels) on the page's picture."""
    from selenium.webdriver.common.action_chains import ActionChains

    size = img.size
    x0, y0, x1, y1 = (v * zoom for v in rect_frame)
    # move_to_element_with_offset measures from the element's centre
    cx, cy = size["width"] / 2, size["height"] / 2
    (ActionChains(browser).move_to_element_with_offset(img, int(x0 - cx), int(y0 - cy))
     .click_and_hold().move_by_offset(int(x1 - x0) // 2, int(y1 - y0) // 2)
     .move_by_offset(int(x1 - x0) - int(x1 - x0) // 2, int(y1 - y0) - int(y1 - y0) // 2)
     .release().perform())


def _rows(path: Path) -> list[dict]:
    with path.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_the_page_streams_overlays_and_teaches(browser, running, tmp_path, request):
    from selenium.webdriver.common.by import By

    from balloon_cli.firmware.cells import Rect, cells_in_rect

    session = running.session
    running.wait_frames(3)
    browser.get(running.server.url)
    img = browser.find_element(By.ID, "frame")
    _wait(lambda: browser.execute_script(
        "const i = document.getElementById('frame'); return i.complete && i.naturalWidth > 0"),
        what="the first frame")
    zoom = browser.execute_script("return status && status.zoom") or \
        _wait(lambda: browser.execute_script("return status && status.zoom"), what="status")
    assert img.size["width"] == 240 * zoom and img.size["height"] == 160 * zoom

    # live: the picture changes as frames arrive
    first = _shot(browser, img)
    shown = _frame_shown(browser)
    _wait(lambda: _frame_shown(browser) > shown + 5, what="more frames")
    second = _shot(browser, img)
    assert first.shape == second.shape
    assert np.abs(first.astype(int) - second.astype(int)).max() > 40  # the disc moved

    # the status panel is filled in
    _wait(lambda: browser.find_element(By.ID, "s-lock").text in ("LOCKED", "no lock"),
          what="the lock state")
    assert browser.find_element(By.ID, "s-ab").text != "–"

    # a drag in target mode appends the cells inside the rectangle, as the camera sent them
    x0, y0, x1, y1 = 96, 56, 136, 84  # 5 x 4 whole cells (8 x 7 px) inside the green patch
    assert PATCH[0] <= x0 and PATCH[1] <= y0 and x1 <= PATCH[2] and y1 <= PATCH[3]
    _drag(browser, img, (x0, y0, x1, y1), zoom)
    target = tmp_path / "target.csv"
    _wait(lambda: session.status()["rows"]["target"] > 0, what="the drag's samples")
    header = next(iter(running.frames.values())).header
    expected = cells_in_rect(Rect(x0, y0, x1 - x0, y1 - y0), header)
    assert len(expected) == 20
    # a background drag on the grey floor
    browser.find_element(By.ID, "mode-background").click()
    _drag(browser, img, (8, 8, 64, 36), zoom)
    _wait(lambda: session.status()["rows"]["background"] > 0, what="the background samples")
    _wait(lambda: "background samples" in browser.find_element(By.ID, "msg").text,
          what="the page's message")

    # fit: the CSVs are committed and fitted into the profile, the page says so
    browser.find_element(By.ID, "fit").click()
    _wait(lambda: "fitted" in browser.find_element(By.ID, "msg").text, timeout=60,
          what="the fit")
    rows = _rows(target)
    assert {(int(r["row"]), int(r["col"])) for r in rows} == set(expected)
    assert len(rows) == len(expected)
    for r in rows:   # exactly the camera's means of that frame's cells
        grid = running.frames[int(r["frame"])].grid
        assert (int(r["a"]), int(r["b"])) == grid.ab[int(r["row"])][int(r["col"])]
        assert r["side"] == "cells"
        assert int(r["a"]) < -10 < int(r["b"])  # green
    bg_rows = _rows(tmp_path / "bg.csv")
    assert bg_rows and all(abs(int(r["a"])) < 10 for r in bg_rows)
    profile_text = Path(session.profile_path).read_text(encoding="utf-8")
    assert "target.csv" in profile_text

    for name in ("filled", "blobs"):
        browser.find_element(By.ID, f"ov-{name}").click()
    time.sleep(2.0)   # the new model locks on; the scatter refreshes every second
    _save_screenshot(browser, tmp_path, request)

    # an overlay toggle changes the picture (the camera is stopped: the same frame)
    running.halt()
    time.sleep(0.3)
    with_heat = _wait(lambda: _settled(browser, img), what="a still picture")
    browser.find_element(By.ID, "ov-heat").click()
    _wait(lambda: browser.execute_script("return document.getElementById('frame').src")
          .find("heat") < 0, what="the toggle")
    time.sleep(0.5)
    without_heat = _settled(browser, img)
    assert np.abs(with_heat.astype(int) - without_heat.astype(int)).max() > 20


def _settled(browser, img):
    a = _shot(browser, img)
    time.sleep(0.3)
    b = _shot(browser, img)
    return a if np.array_equal(a, b) else None


def _save_screenshot(browser, tmp_path: Path, request) -> None:
    png = browser.get_screenshot_as_png()
    shot = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    ok, buf = cv2.imencode(".png", shot, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    data = buf.tobytes()
    while len(data) > MAX_SCREENSHOT_BYTES:   # keep the committed image small
        shot = cv2.resize(shot, None, fx=0.85, fy=0.85, interpolation=cv2.INTER_AREA)
        data = cv2.imencode(".png", shot, [cv2.IMWRITE_PNG_COMPRESSION, 9])[1].tobytes()
    (tmp_path / "view.png").write_bytes(data)
    if request.config.getoption("--update-golden") or not SCREENSHOT.exists():
        SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
        SCREENSHOT.write_bytes(data)
