"""Pictures of the 3D scene's canvas in Chromium for pixel checks: taken once the browser's
camera has reached the view asked for and the picture has stopped changing."""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


@contextlib.contextmanager
def scene_page(data_dir: Path, query: str, width: int, height: int, shows: str):
    """A real app server on ``data_dir`` and Chromium on its 3D scene at ``?query``, once the
    page shows the text ``shows`` (e.g. the frame counter), with viser's notices hidden:
    yields (server, page, the scene of the page's session)."""
    from app_fixtures import start_server
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: apt-get install chromium")
    server = start_server(data_dir)
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(f"{server.scene_url}?{query}")
            page.get_by_text(shows).first.wait_for(timeout=90_000)
            page.add_style_tag(content=".mantine-Notifications-root { display: none "
                                       "!important; }")
            deadline = time.monotonic() + 30
            while not server.sessions and time.monotonic() < deadline:
                time.sleep(0.05)
            (session,) = server.sessions.values()
            yield server, page, session.scene
            browser.close()
    finally:
        server.stop()


def canvas(page) -> np.ndarray:
    """The 3D canvas as a BGR int16 array (cut from a page screenshot)."""
    import cv2

    png = page.screenshot(clip=page.locator("canvas").first.bounding_box())
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR).astype(np.int16)


def arrived(scene, name: str, timeout_s: float = 60.0) -> None:
    """Wait until the browser reports its camera where the view ``name`` puts it (viser's
    client moves the camera there smoothly, slowly on a loaded machine)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if scene.view_name == name:
            at = np.asarray(scene.target.camera.position)
            if np.linalg.norm(at - np.asarray(scene.views[name].position)) < 0.01:
                return
        time.sleep(0.05)
    raise AssertionError(f"the browser's camera did not reach the {name} view")


def settled(page, before: np.ndarray | None = None, timeout_s: float = 60.0) -> np.ndarray:
    """The canvas once three pictures 0.5 s apart are the same (and differ from ``before``)."""
    deadline = time.monotonic() + timeout_s
    same, last = 0, canvas(page)
    while time.monotonic() < deadline:
        time.sleep(0.5)
        now = canvas(page)
        as_before = before is not None and np.array_equal(now, before)
        same = same + 1 if np.array_equal(now, last) and not as_before else 0
        if same >= 2:
            return now
        last = now
    raise AssertionError("the 3D canvas did not settle")
