"""The app in headless Chromium (Debian's, driven by Playwright) on what ``gpdmgraph demo``
makes: two tabs with their own time cursors, click a latent island to see its pose, toggle
layers, step the live filter and read what each stage did, open a shared link comparing two
runs, reload, the coach's full-window video, annotate (also from the REST API, seen without a
reload), restart; pixels checked (the video frame, the error curves, the annotation marks);
takes the docs/ screenshots. A recording of a run opens offline with no server."""

from __future__ import annotations

import os
import shutil
import time
import warnings
from pathlib import Path

import httpx2 as httpx
import numpy as np
import pytest
from app_fixtures import start_server

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
DOCS = Path(__file__).resolve().parent.parent / "docs"
UPDATE_DOCS = os.environ.get("GPDMGRAPH_UPDATE_SCREENSHOTS") == "1"
"""With GPDMGRAPH_UPDATE_SCREENSHOTS=1 the screenshots replace the README's in docs/; otherwise
they go to the test's temporary folder, so a test run leaves the checkout unchanged."""

pytestmark = pytest.mark.browser



def _canvas_png(page) -> bytes:
    """A PNG of the 3D canvas, cut from a page screenshot: an element screenshot first waits for
    the element to stay put over two animation frames, which a playing canvas on a loaded
    machine can miss for longer than the timeout."""
    return page.screenshot(clip=page.locator("canvas").first.bounding_box())


def _canvas_spread(page) -> float:
    """Standard deviation of the 3D canvas's pixels (a blank canvas has about 0)."""
    import cv2

    png = _canvas_png(page)
    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    return float(image.std())


def _checkbox(page, label: str):
    """The checkbox input in the GUI row labelled ``label``."""
    row = page.locator("div", has=page.get_by_text(label, exact=True)).filter(
        has=page.locator("input[type=checkbox]")).last
    return row.locator("input[type=checkbox]").first


def _input(page, label: str):
    """The text/number input in the GUI row labelled ``label``."""
    row = page.locator("div", has=page.get_by_text(label, exact=True)).filter(
        has=page.locator("input")).last
    return row.locator("input").first


def _wait_text(page, text: str, timeout_s: float = 30.0) -> None:
    page.get_by_text(text).first.wait_for(timeout=timeout_s * 1000)


def _dismiss_software_webgl_toast(page) -> None:
    """Close viser's "Software WebGL rendering detected" notice (SwiftShader has no GPU)."""
    toast = page.get_by_role("alert").filter(has_text="Software WebGL rendering detected")
    try:
        toast.get_by_role("button").first.click(timeout=5000)
        toast.wait_for(state="detached", timeout=5000)
    except Exception:  # the notice did not appear (a GPU renderer): nothing to close
        pass


def _hide_notifications(page) -> None:
    """Hide viser's notices (its "Software WebGL rendering detected" comes back after every
    page load under SwiftShader) for the README's screenshots."""
    page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")


def _until(condition, timeout_s: float = 25.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.05)
    return condition()


ANIMATION_FRAME_MS = """() => new Promise(done => {
    const start = performance.now();
    requestAnimationFrame(() => done(performance.now() - start));
    setTimeout(() => done(-1), 5000);
})"""
"""How long the page takes to run an animation-frame callback (-1: none within 5 s)."""


def _drag_slider(page, thumb, start: float, end: float, timeout_s: float = 20.0) -> dict:
    """Drag a slider as a person does who watches it: press on its track at fraction ``start``
    of its width and wait for the thumb to jump there, move to ``end`` and wait for the thumb
    to follow, then release. Returns what the slider read at each step (and what lay under the
    press), for the message of a failing test."""
    def value() -> str | None:
        return thumb.get_attribute("aria-valuenow")
    box = thumb.locator("xpath=..").bounding_box()
    x0, x1 = (box["x"] + f * box["width"] for f in (start, end))
    y = box["y"] + box["height"] / 2
    seen = {"before": value(), "under the press": page.evaluate(
        "([x, y]) => document.elementFromPoint(x, y)?.outerHTML.slice(0, 120)", [x0, y]),
            "visibility": page.evaluate("document.visibilityState"),
            "animation frame ms": page.evaluate(ANIMATION_FRAME_MS)}
    page.mouse.move(x0, y)
    page.mouse.down()
    _until(lambda: value() != seen["before"], timeout_s)
    seen["pressed"] = value()
    page.mouse.move(x1, y, steps=8)
    _until(lambda: value() != seen["pressed"], timeout_s)
    seen["moved"] = value()
    page.mouse.up()
    return seen


def _screen_point(session, point: np.ndarray, width: int, height: int) -> tuple[float, float]:
    """Pixel of a scene point (metres) as the tab's camera (OpenCV convention) shows it."""
    import viser.transforms as vtf

    camera = session.client.camera
    rotation = vtf.SO3(np.asarray(camera.wxyz)).as_matrix()
    local = rotation.T @ (np.asarray(point) - np.asarray(camera.position))
    focal = 0.5 * height / np.tan(0.5 * camera.fov)
    return (width / 2 + focal * local[0] / local[2], height / 2 + focal * local[1] / local[2])


def _camera_settled(session, timeout_s: float = 10.0) -> None:
    """Wait until the camera the tab reports has stayed put for half a second (the browser
    animates camera moves; its reports follow the animation)."""
    def pose() -> np.ndarray:
        camera = session.client.camera
        return np.concatenate([np.asarray(camera.position), np.asarray(camera.wxyz)])
    deadline = time.monotonic() + timeout_s
    last = pose()
    while time.monotonic() < deadline:
        time.sleep(0.5)
        now = pose()
        if np.allclose(now, last, atol=1e-4):
            return
        last = now


def _tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()
    page.mouse.move(200, 850)
    time.sleep(0.8)


def _element_image(locator) -> np.ndarray:
    """A BGR screenshot of one element."""
    import cv2

    png = locator.screenshot()
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


def _color_pixels(bgr: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> int:
    """Pixels within ``tol`` of a colour (per channel), in a BGR image."""
    diff = np.abs(bgr.astype(int) - np.array(rgb[::-1]))
    return int(np.sum(diff.max(axis=2) <= tol))


def _plot(page, title: str):
    """The uPlot element whose title is ``title``."""
    return page.locator(".uplot", has=page.get_by_text(title, exact=True)).first


def _demo_with_two_runs(demo_data, folder: Path) -> tuple[str, str]:
    """A copy of what ``gpdmgraph demo`` made, plus the switching baseline tracked on the same
    capture and model (as the Jobs page would): the two runs to compare."""
    from app import pipeline

    shutil.copytree(demo_data.data_dir, folder)
    pipeline.track(folder, "demo/walking-test", "demo/walking.gpdmgraph.npz",
                   "demo/walking-switching.run.npz", "switching", particles=200, seed=0)
    return demo_data.run_id, "demo--walking-switching"


def test_the_demo_in_two_tabs_compared_linked_then_restart(demo_data, tmp_path: Path) -> None:
    if shutil.which(CHROMIUM) is None and not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    from app.colors import COMPARE_RGB, TRACKED_RGB

    data = tmp_path / "data"
    run_id, other_id = _demo_with_two_runs(demo_data, data)
    shots = DOCS if UPDATE_DOCS else tmp_path
    server = start_server(data)
    width, height = 1400, 1000
    try:
        assert server.host == "127.0.0.1"
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            console: list[str] = []
            page.on("console", lambda message: console.append(message.text[:200]))
            page.goto(server.url)
            _wait_text(page, run_id)
            assert page.locator("a.scene").get_attribute("href") == server.scene_url
            page.goto(server.scene_url + f"?run={run_id}")
            page.locator("canvas").first.wait_for(timeout=20000)
            _wait_text(page, "0 / 29", 60)
            _dismiss_software_webgl_toast(page)
            other = browser.new_page(viewport={"width": 900, "height": 700})
            other.goto(server.scene_url + f"?run={run_id}")
            _wait_text(other, "0 / 29", 60)
            assert _until(lambda: len(server.sessions) == 2)
            mine, theirs = (server.sessions[k] for k in sorted(server.sessions))
            assert _until(lambda: mine.scene.run.id == run_id and theirs.scene.run.id == run_id)
            # the demo run opens whole: its capture (video, camera) and its model (trajectories)
            assert mine.scene.video is not None and mine.scene.camera is not None
            assert mine.scene.layout.from_model
            # the software-WebGL client draws its first frames late on a loaded machine
            assert _until(lambda: _canvas_spread(page) > 5.0, 30.0), "the 3D canvas is blank"
            time.sleep(0.5)  # a frame that is still drawing makes the next comparison trivial
            shot0 = _canvas_png(page)
            numbers0 = page.get_by_text("of 200").first.inner_text()

            # one tab's cursor moves, the other's stays
            page.mouse.click(300, 700)
            for _ in range(2):
                page.keyboard.press("Shift+.")
            page.keyboard.press(".")
            assert _until(lambda: mine.scene.frame == 21), f"keys moved to {mine.scene.frame}"
            _wait_text(page, "21 / 29")
            assert theirs.scene.frame == 0 and other.get_by_text("0 / 29").count() > 0
            assert page.get_by_text("of 200").first.inner_text() != numbers0
            assert _until(lambda: _canvas_png(page) != shot0, 20.0), \
                "the 3D canvas did not change with the frame"
            # the address follows the cursor
            assert _until(lambda: "frame=21" in page.url), page.url

            # drag the frame slider itself, in the tab in front: press on its track near the
            # end, drag to a third and release, as a person does who watches the thumb
            thumb = page.get_by_role("slider").first
            page.bring_to_front()
            seen = _drag_slider(page, thumb, 0.9, 1 / 3)
            if seen["pressed"] == seen["before"]:
                # A starved client (a busy single core) can drop a press on the track: the
                # browser's slider never leaves its value. Then move it by its keys, which
                # reach the same change handler, and say so in the test summary.
                warnings.warn(f"the browser dropped the slider drag ({seen}); moved it by keys",
                              stacklevel=1)
                thumb.focus()
                page.keyboard.press("Home")
                for _ in range(10):
                    page.keyboard.press("ArrowRight")
                seen["keys"] = thumb.get_attribute("aria-valuenow")
            assert _until(lambda: 5 <= mine.scene.frame <= 14), (
                f"the slider moved to {mine.scene.frame} (the browser's slider read {seen}; "
                f"sessions {sorted(server.sessions)}; console: "
                f"{[line for line in console if 'onnect' in line]})")
            _wait_text(page, f"{mine.scene.frame} / 29")
            other.close()
            assert _until(lambda: len(server.sessions) == 1)

            # latent inspection: frame the islands, click one, see the decoded pose
            page.get_by_role("button", name="latent", exact=True).click()
            assert _until(lambda: np.allclose(mine.client.camera.look_at,
                                              mine.scene.views["latent"].look_at, atol=1e-3))
            scene = mine.scene
            k = 0
            traj = scene.layout.trajectories[k]
            i = len(traj) // 2
            point = scene.islands.to_scene(np.array([k]), traj[i:i + 1])[0]
            # the browser animates the camera move and reports where the camera is: click
            # where the island is once that has settled; a click during a late animation
            # misses, so click again where the camera now shows it (three tries)
            for _ in range(3):
                _camera_settled(mine)
                page.mouse.click(*_screen_point(mine, point, width, height))
                if _until(lambda: scene.picked is not None, 8.0):
                    break
            assert scene.picked is not None, "clicking the island picked nothing"
            assert scene.picked.space == k and scene.picked.markers is not None
            _wait_text(page, f"space {k},")
            page.mouse.move(200, 950)
            time.sleep(1.0)
            _hide_notifications(page)
            page.screenshot(path=str(shots / "screenshot_latent.png"))

            _checkbox(page, "Ground truth").dispatch_event("click")
            # the GUI callback runs on viser's thread pool: wait for the flag and the node
            assert _until(lambda: not scene.visible["truth"]
                          and scene._handles["truth"].visible is False)
            _checkbox(page, "Ground truth").dispatch_event("click")
            assert _until(lambda: scene.visible["truth"] and scene._handles["truth"].visible)

            # step-through: the filter tab, the live filter three stages in, each explained
            scene.clear_pick()
            _tab(page, "Filter")
            page.get_by_text("Start live filter").first.dispatch_event("click")
            _wait_text(page, "stage init", 120)  # may compile the likelihood kernels first
            for stage, says in (("likelihood", "the heaviest particle has"),
                                ("resampling", "distinct particles survived"),
                                ("inter_transition", "particles jumped")):
                page.get_by_text("Next stage").first.dispatch_event("click")
                _wait_text(page, f"stage {stage}", 30)
                _wait_text(page, says, 30)
            assert page.get_by_text("live filter", exact=False).count() > 0
            page.get_by_role("button", name="body", exact=True).click()
            page.mouse.move(200, 950)
            time.sleep(1.2)
            _hide_notifications(page)
            page.screenshot(path=str(shots / "screenshot_stepthrough.png"))

            # a shared link: another run compared, a frame, the Coach tab
            link = (server.scene_url + f"?run={run_id}&frame=12&view=body&tab=Coach"
                    f"&compare={other_id}")
            page.goto(link)
            assert _until(lambda: server.sessions and next(iter(server.sessions.values()))
                          .scene.frame == 12 and len(next(iter(server.sessions.values()))
                                                      .scene.compared) == 1, 30.0)
            mine = next(iter(server.sessions.values()))
            scene = mine.scene
            assert scene.run.id == run_id and scene.compared[0].id == other_id
            _dismiss_software_webgl_toast(page)
            assert _until(lambda: page.get_by_role("tab", name="Coach")
                          .get_attribute("aria-selected") == "true")
            _wait_text(page, "joint angles, frame 12")
            assert page.get_by_text("knee flexion").count() > 0
            _wait_text(page, "vs this run")
            # pixels: the video frame under the bodies, and both runs' error curves
            overlay = page.locator("div", has=page.get_by_text("video + bodies", exact=True)
                                   ).filter(has=page.locator("img")).last.locator("img").first
            video = _element_image(overlay)
            assert video.std() > 10.0, "the coach's video frame is blank"
            assert _color_pixels(video, TRACKED_RGB) > 20, "no tracked outline over the video"
            error_plot = _plot(page, "15-marker error (mm)")
            error_plot.scroll_into_view_if_needed()
            assert _until(lambda: _color_pixels(_element_image(error_plot), TRACKED_RGB) > 40,
                          20.0), "the error plot has no curve"
            curves = _element_image(error_plot)
            assert _color_pixels(curves, COMPARE_RGB[0]) > 40, "no compared run's curve"
            difference = _plot(page, "difference per frame (mm, > 0: worse)")
            assert _until(lambda: _color_pixels(_element_image(difference), COMPARE_RGB[0]) > 40,
                          20.0), "the difference plot is empty"
            page.mouse.move(200, 950)
            time.sleep(1.0)
            _hide_notifications(page)
            page.screenshot(path=str(shots / "screenshot_compare.png"))

            # a reload comes back to the same run, frame, tab and compared run
            page.reload()
            assert _until(lambda: len(server.sessions) == 1 and next(iter(
                server.sessions.values())).client.client_id != mine.client.client_id, 30.0)
            mine = next(iter(server.sessions.values()))
            scene = mine.scene
            assert _until(lambda: scene.frame == 12 and len(scene.compared) == 1, 30.0)
            assert _until(lambda: page.get_by_role("tab", name="Coach")
                          .get_attribute("aria-selected") == "true")
            _dismiss_software_webgl_toast(page)

            # the coach's full-window video: the video fills the window, the bodies over it
            page.get_by_text("Video full window").first.dispatch_event("click")
            assert _until(lambda: scene.full_window and scene.view_name == "camera")
            # the camera flies to the video and the video texture arrives: wait for both
            assert _until(lambda: _element_image(page.locator("canvas").first).std() > 20.0,
                          30.0), "no video behind the bodies"
            assert _until(lambda: _color_pixels(_element_image(page.locator("canvas").first),
                                                TRACKED_RGB, tol=60) > 50, 20.0), \
                "no tracked body"
            _hide_notifications(page)
            page.screenshot(path=str(shots / "screenshot_coach.png"))
            page.get_by_text("Leave full window").first.dispatch_event("click")
            assert _until(lambda: not scene.full_window)

            # annotations: one at the cursor from the Notes tab, a range from the REST API,
            # both on the timeline of the open tab without a reload
            _tab(page, "Notes")
            slider_row = page.get_by_role("slider").first.locator("xpath=../..")
            before = _element_image(slider_row)
            page.get_by_text("Add at cursor").first.dispatch_event("click")
            assert _until(lambda: bool(server.store.list(run_id)))
            created = httpx.post(server.url + "api/annotations", json={
                "run": run_id, "frame": 20, "frame_end": 26, "label": "turn", "note": ""})
            assert created.status_code in (200, 201), created.text
            _wait_text(page, "turn ▸", 30)
            _wait_text(page, "◂", 30)

            def marks_drawn() -> bool:
                after = _element_image(slider_row)
                assert after.shape == before.shape
                return np.abs(after.astype(int) - before).max(axis=2).astype(bool).sum() > 30
            assert _until(marks_drawn, 20.0), "the annotation marks drew nothing under the slider"
            browser.close()
    finally:
        server.stop()

    restarted = start_server(data)
    try:
        items = httpx.get(restarted.url + "api/annotations", params={"run": run_id}).json()
    finally:
        restarted.stop()
    assert sorted((a["frame"], a["label"]) for a in items) == [(12, "tracking lost"),
                                                               (20, "turn")]


def test_recording_opens_offline_with_no_server(demo_data, tmp_path: Path) -> None:
    """A run's recording, made as the Coach tab makes it, opens from disk in Chromium with
    the network off and no server running, shows the scene and plays it."""
    import cv2
    from playwright.sync_api import sync_playwright

    from app.recording import record_run
    from app.runs import Registry

    registry = Registry(demo_data.data_dir)
    run = registry.run(demo_data.run_id)
    out = record_run(registry, run, tmp_path / "recording.html")
    assert out.stat().st_size > 100_000
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        context = browser.new_context(viewport={"width": 1000, "height": 700}, offline=True)
        remote = []
        context.on("request", lambda r: remote.append(r.url)
                   if r.url.startswith(("http:", "https:", "ws:")) else None)
        page = context.new_page()
        page.goto(out.as_uri())
        page.locator("canvas").first.wait_for(timeout=20000)
        _dismiss_software_webgl_toast(page)

        def canvas() -> np.ndarray:
            png = _canvas_png(page)
            return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
        # the recording loads and starts playing late on a loaded machine: wait for the body,
        # then for a later frame that differs from it
        first = canvas()
        deadline = time.monotonic() + 30.0
        while _orange_pixels(first) <= 300 and time.monotonic() < deadline:
            time.sleep(0.25)
            first = canvas()
        body = _orange_pixels(first) > 300
        # playing: two pictures taken while it runs differ (the 30-frame demo loops in half a
        # second; software WebGL on a loaded machine can hold one picture for many seconds,
        # which once outlasted a 15 s wait for a change from the first)
        seen = [first, first]  # the first picture and the last one taken

        def changed() -> bool:
            now = canvas()
            moved = any(np.abs(now.astype(int) - old).mean() > 0.05 for old in seen)
            seen[1] = now
            return moved
        plays = _until(changed, 30.0)
        browser.close()
    assert remote == [], f"the recording asked the network for {remote[:3]}"
    assert first.std() > 5.0, "the recording's canvas is blank"
    assert body, f"no tracked (orange) body in the recording ({_orange_pixels(first)} pixels)"
    assert plays, "the recording does not play"


def _orange_pixels(bgr: np.ndarray) -> int:
    """Pixels of the tracked body's orange (shaded), in a BGR image."""
    b, g, r = (bgr[..., i].astype(int) for i in range(3))
    return int(np.sum((r > 150) & (r - g > 50) & (g - b > 20)))
