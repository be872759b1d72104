"""The app in headless Chromium (Debian's, driven by Playwright): scrub, toggle, step the live
filter, annotate, restart; takes the docs/ screenshots of the three uses."""

from __future__ import annotations

import shutil
import socket
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from test_api import RUN_ID, make_small_run

from app.server import AppServer

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
DOCS = Path(__file__).resolve().parent.parent / "docs"

pytestmark = pytest.mark.browser


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _canvas_spread(page) -> float:
    """Standard deviation of the 3D canvas's pixels (a blank canvas has about 0)."""
    import cv2

    png = page.locator("canvas").first.screenshot()
    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    return float(image.std())


def _checkbox(page, label: str):
    """The checkbox input in the GUI row labelled ``label``."""
    row = page.locator("div", has=page.get_by_text(label, exact=True)).filter(
        has=page.locator("input[type=checkbox]")).last
    return row.locator("input[type=checkbox]").first


def _wait_text(page, text: str, timeout_s: float = 15.0) -> None:
    page.get_by_text(text).first.wait_for(timeout=timeout_s * 1000)


def test_scrub_toggle_step_annotate_restart(tmp_path: Path) -> None:
    if shutil.which(CHROMIUM) is None and not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    make_small_run(tmp_path)
    port = _free_port()
    server = AppServer(tmp_path, port=port, viser_port=_free_port()).start()
    try:
        assert server.host == "127.0.0.1"
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(server.url)
            _wait_text(page, RUN_ID)
            assert page.locator("a.scene").get_attribute("href") == server.scene_url
            page.goto(server.scene_url)
            page.locator("canvas").first.wait_for(timeout=20000)
            _wait_text(page, "frame")
            _wait_text(page, "0 / 29")
            time.sleep(2.0)
            spread0 = _canvas_spread(page)
            assert spread0 > 5.0, "the 3D canvas is blank"
            page.screenshot(path=str(DOCS / "screenshot_latent.png"))
            shot0 = page.locator("canvas").first.screenshot()
            numbers0 = page.get_by_text("of 200").first.inner_text()

            page.mouse.click(300, 600)
            for _ in range(2):
                page.keyboard.press("Shift+.")
            page.keyboard.press(".")
            time.sleep(1.5)
            assert server.scene.frame == 21, f"keys moved to frame {server.scene.frame}"
            _wait_text(page, "21 / 29")
            assert page.get_by_text("of 200").first.inner_text() != numbers0
            assert page.locator("canvas").first.screenshot() != shot0

            _checkbox(page, "Ground truth").dispatch_event("click")
            deadline = time.monotonic() + 10
            while server.scene.visible["truth"] and time.monotonic() < deadline:
                time.sleep(0.05)
            assert server.scene._handles["truth"].visible is False
            _checkbox(page, "Ground truth").dispatch_event("click")
            page.get_by_text("2D view (coach)").first.scroll_into_view_if_needed()
            time.sleep(1.0)
            page.screenshot(path=str(DOCS / "screenshot_coach.png"))

            page.get_by_text("Start live filter").first.dispatch_event("click")
            _wait_text(page, "stage init", 30)
            page.get_by_text("Next stage").first.dispatch_event("click")
            _wait_text(page, "stage likelihood", 30)
            page.get_by_text("Next stage").first.dispatch_event("click")
            _wait_text(page, "stage resampling", 30)
            time.sleep(1.0)
            page.screenshot(path=str(DOCS / "screenshot_stepthrough.png"))

            page.get_by_text("Add at cursor").first.dispatch_event("click")
            deadline = time.monotonic() + 10
            while not server.store.list(RUN_ID) and time.monotonic() < deadline:
                time.sleep(0.05)
            browser.close()
    finally:
        server.stop()

    restarted = AppServer(tmp_path, port=_free_port(), viser_port=_free_port()).start()
    try:
        items = httpx.get(restarted.url + "api/annotations", params={"run": RUN_ID}).json()
    finally:
        restarted.stop()
    assert len(items) == 1 and items[0]["label"] == "tracking lost"
    assert items[0]["frame"] == 0 or items[0]["frame"] == 21
