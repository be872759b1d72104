"""Pictures of the 3D scene's canvas in Chromium for pixel checks: taken once the browser's
camera has reached the view asked for and the picture has stopped changing."""

from __future__ import annotations

import time

import numpy as np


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
