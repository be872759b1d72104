"""The pages' frame fields in headless Chromium (the review of 2026-12-21): an emptied frame
field was sent as frame 0 (an annotation at a frame nobody chose) or as a request for
``/frames/`` (the viewer said "404: Not Found"), and a typo in a table cell cleared a range's
end (``Number("abc")`` is NaN, which JSON sends as null)."""

from __future__ import annotations

import contextlib
import re
from pathlib import Path

import pytest
from app_fixtures import RUN_ID, make_data, start_server

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    app = start_server(make_data(tmp_path_factory.mktemp("review") / "data"))
    yield app
    app.stop()


@pytest.fixture(scope="module")
def page(server):
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: apt-get install chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield browser.new_page()
        browser.close()


def _open(page, server, path: str) -> None:
    page.goto(server.url.rstrip("/") + path)
    page.wait_for_function("document.body.dataset.live === 'open'", timeout=30_000)


def test_an_empty_frame_adds_no_annotation(page, server) -> None:
    _open(page, server, "/annotations")
    page.fill("#frame", "")
    page.fill("#label", "foot strike")
    page.click("#add button[type=submit]")
    page.wait_for_timeout(500)
    assert page.eval_on_selector("#frame", "input => input.validity.valueMissing")
    assert server.store.list(RUN_ID) == []  # it was added at frame 0
    page.fill("#frame", "4")
    page.click("#add button[type=submit]")
    page.locator("#annotations tbody tr").first.wait_for(timeout=10_000)
    assert [(a.frame, a.label) for a in server.store.list(RUN_ID)] == [(4, "foot strike")]


def test_an_empty_label_adds_nothing_and_the_browser_says_why(page, server) -> None:
    # it was sent, and the page said "422: label: String should have at least 1 character"
    before = len(server.store.list(RUN_ID))
    _open(page, server, "/annotations")
    page.fill("#frame", "3")
    page.fill("#label", "")
    page.click("#add button[type=submit]")
    page.wait_for_timeout(500)
    assert page.eval_on_selector("#label", "input => input.validity.valueMissing")
    assert page.inner_text("#error") == "" and len(server.store.list(RUN_ID)) == before


def test_a_typo_in_a_frame_cell_changes_nothing_and_says_why(page, server) -> None:
    item = server.store.add({"run": RUN_ID, "frame": 2, "frame_end": 6, "label": "stride"})
    _open(page, server, "/annotations")
    cell = page.locator(f'input[data-id="{item.id}"][data-field="frame_end"]')
    cell.fill("6x")
    cell.dispatch_event("change")
    page.wait_for_timeout(500)
    stored = server.store.get(item.id)
    assert (stored.frame, stored.frame_end) == (2, 6)  # the range end was cleared
    assert page.inner_text("#error") == ('frame_end: "6x" is not a frame (a whole number, '
                                         "0 or more)")
    assert cell.input_value() == "6"


def test_the_viewer_asks_for_a_frame_instead_of_saying_not_found(page, server) -> None:
    _open(page, server, "/")
    page.locator("#run option").first.wait_for(state="attached", timeout=10_000)
    page.fill("#frame", "")
    page.click("#viewer button[type=submit]")
    page.wait_for_timeout(500)
    assert page.eval_on_selector("#frame", "input => input.validity.valueMissing")
    assert "Not Found" not in page.inner_text("#frameinfo")
    page.fill("#frame", "3")
    page.click("#viewer button[type=submit]")
    page.wait_for_function("document.getElementById('frameinfo').textContent.startsWith("
                           "'frame 3')", timeout=10_000)


def test_the_viewer_takes_only_the_runs_frames(page, server) -> None:
    # frame 40 of a 12-frame run was asked for: "422: frame 40 is outside 0..11", under the
    # picture of the frame shown before
    _open(page, server, "/")
    page.locator("#run option").first.wait_for(state="attached", timeout=10_000)
    page.fill("#frame", "3")
    page.click("#viewer button[type=submit]")
    page.wait_for_function("document.getElementById('frameinfo').textContent.startsWith("
                           "'frame 3')", timeout=10_000)
    assert page.get_attribute("#frame", "max") == "11"
    page.fill("#frame", "40")
    page.click("#viewer button[type=submit]")
    page.wait_for_timeout(500)
    assert page.eval_on_selector("#frame", "input => input.validity.rangeOverflow")
    assert page.inner_text("#frameinfo").startswith("frame 3")  # nothing was asked
    page.fill("#frame", "11")
    page.click("#viewer button[type=submit]")
    page.wait_for_function("document.getElementById('frameinfo').textContent.startsWith("
                           "'frame 11')", timeout=10_000)


@contextlib.contextmanager
def _only_local(page, host: str):
    """Every request the page makes is listed, and only those to ``host`` go through: the page
    as it works without the internet."""
    asked: list[str] = []

    def only_local(route) -> None:
        asked.append(route.request.url)
        if route.request.url.startswith(host):
            route.continue_()
        else:
            route.abort()

    page.route("**/*", only_local)
    try:
        yield asked
    finally:
        page.unroute("**/*")


def test_the_api_page_lists_every_endpoint_offline(page, server) -> None:
    # the header's "API" went to FastAPI's /docs, whose Swagger UI loads from a CDN: blank
    # without the internet. Here nothing but the app's own address is reachable.
    import httpx2 as httpx

    host = server.url.rstrip("/")
    with _only_local(page, host) as asked:
        for path in ("/", "/jobs", "/annotations"):
            _open(page, server, path)
            assert page.get_by_role("link", name="API", exact=True).get_attribute(
                "href") == "/api-docs"
        page.get_by_role("link", name="API", exact=True).click()
        page.locator("details").first.wait_for(timeout=10_000)
        spec = httpx.get(host + "/openapi.json").json()
        operations = [f"{m.upper()} {p}" for p, ms in spec["paths"].items() for m in ms]
        shown = page.locator("details summary code").all_inner_texts()
        assert sorted(shown) == sorted(operations) and len(shown) > 20
        jobs = page.locator("details", has=page.locator("summary code", has_text=re.compile(
            r"^POST /api/jobs$")))
        jobs.locator("summary").click()
        assert "kind *" in jobs.inner_text() and "409" in jobs.inner_text()
        assert all(url.startswith(host) for url in asked), asked


def test_the_api_page_shows_the_docstrings_code_as_code(page, server) -> None:
    # the descriptions' ``overwrite`` and ``/api/jobs/{id}`` showed with their backticks
    page.goto(server.url.rstrip("/") + "/api-docs")
    page.locator("details").first.wait_for(timeout=10_000)
    assert "`" not in page.locator("#endpoints").text_content()
    uploads = page.locator("details", has=page.locator("summary code", has_text=re.compile(
        r"^POST /api/uploads$")))
    codes = uploads.locator("p code").all_text_contents()
    assert "overwrite" in codes and "/api/jobs/{id}" in codes


def test_swagger_ui_renders_every_operation_offline(page, server) -> None:
    # FastAPI's /docs loaded Swagger UI's script and style from cdn.jsdelivr.net (and its icon
    # from fastapi.tiangolo.com): blank without the internet. Now the app serves them; here
    # nothing but the app's own address is reachable, and nothing else is even asked for.
    import httpx2 as httpx

    host = server.url.rstrip("/")
    with _only_local(page, host) as asked:
        page.goto(host + "/api-docs")
        page.get_by_role("link", name="Swagger UI").click()
        page.wait_for_url(host + "/docs")
        page.locator(".opblock").first.wait_for(timeout=30_000)
        spec = httpx.get(host + "/openapi.json").json()
        operations = sorted(f"{m.upper()} {p}" for p, ms in spec["paths"].items() for m in ms)
        shown = sorted(page.evaluate("""() => [...document.querySelectorAll('.opblock')].map(
            (b) => b.querySelector('.opblock-summary-method').textContent + ' '
                 + b.querySelector('.opblock-summary-path').dataset.path)"""))
        assert shown == operations and len(shown) > 20
        assert page.locator(".info .title").inner_text().startswith("gpdmgraph")
        # a request tried from the page reaches the app (Try it out, Execute)
        listing = page.locator(".opblock", has=page.locator(
            ".opblock-summary-path[data-path='/api/runs']")).filter(
            has=page.locator(".opblock-summary-method", has_text="GET")).first
        listing.locator(".opblock-summary").click()
        listing.get_by_role("button", name="Try it out").click()
        listing.get_by_role("button", name="Execute").click()
        status = listing.locator(".live-responses-table tbody .response-col_status").first
        status.wait_for(timeout=10_000)
        assert status.inner_text().strip() == "200"
        assert f"{host}/api/runs" in asked
        assert all(url.startswith(host) for url in asked), [u for u in asked
                                                            if not u.startswith(host)]
        page.goto(host + "/redoc")  # ReDoc loads from CDNs too: it goes to /docs
        page.wait_for_url(host + "/docs")


def test_a_bundled_short_name_says_which_take_it_is(page, server) -> None:
    # "walk", "slow_walk", "kata", "jog" and "bvh" were listed as motions of their own: a
    # model could learn 07_01 twice, as "07_01" and as "walk"
    import httpx2 as httpx

    listed = httpx.get(server.url.rstrip("/") + "/api/mocap").json()
    bundled = {item["id"]: item.get("alias_of") for item in listed if item["bundled"]}
    assert {name: of for name, of in bundled.items() if of} == {
        "bvh": "131_01", "jog": "jog_014", "kata": "135_06", "slow_walk": "07_05",
        "walk": "07_01"}
    assert bundled["07_01"] is None
    _open(page, server, "/jobs")
    page.get_by_role("tab", name="Learn a model").click()
    option = page.locator("#field-mocap-list option[value=walk]")
    option.wait_for(state="attached", timeout=10_000)
    assert option.get_attribute("label") == "walk (the same take as 07_01)"
    assert page.locator("#field-mocap-list option[value='07_01']").get_attribute(
        "label") == "07_01"


def _text_runs(strip) -> list[tuple[int, int]]:
    """Column ranges of the dark grey (text) pixels of a BGR strip, split at empty columns
    (the slider's blue thumb and mark dots reach into its top rows: they are not text)."""
    strip = strip[3:].astype(int)
    grey = strip.max(axis=2) - strip.min(axis=2) < 40
    inked = ((strip.min(axis=2) < 170) & grey).any(axis=0)
    runs, start = [], None
    for column, ink in enumerate([*inked, False]):
        if ink and start is None:
            start = column
        elif not ink and start is not None:
            runs.append((start, column - 1))
            start = None
    return runs


def test_annotation_marks_a_frame_apart_stay_legible(page, server) -> None:
    # three annotations on frames 2-4 and a range 8-9 of a 12-frame run: their labels were
    # drawn on top of each other under the frame slider ("foot strike", "lost" and "turn" in
    # one smudge); now "foot strike" and "lost" are one mark saying "2 notes", "turn" has room
    # of its own, and the range's end joins its start
    import cv2
    import numpy as np

    for item in server.store.list(RUN_ID):  # the other tests' annotations
        server.store.delete(item.id)
    added = [server.store.add({"run": RUN_ID, "frame": f, "label": label, **extra}) for
             f, label, extra in ((2, "foot strike", {}), (3, "lost", {}), (4, "turn", {}),
                                 (8, "stride", {"frame_end": 9}))]
    try:
        page.set_viewport_size({"width": 1400, "height": 1000})
        page.goto(server.scene_url + f"?run={RUN_ID}&frame=6")  # the thumb between marks
        labels = page.locator(".mantine-Slider-markLabel")
        page.wait_for_function("document.querySelectorAll('.mantine-Slider-markLabel')"
                               ".length > 0 && [...document.querySelectorAll("
                               "'.mantine-Slider-markLabel')].some(e => e.textContent === "
                               "'2 notes')", timeout=30_000)
        assert labels.all_inner_texts() == ["0", "2 notes", "turn", "stride ▸", "11"]
        boxes = [labels.nth(i).bounding_box() for i in range(labels.count())]
        left = min(b["x"] for b in boxes) - 4
        clip = {"x": left, "y": boxes[0]["y"], "height": boxes[0]["height"],
                "width": max(b["x"] + b["width"] for b in boxes) + 4 - left}
        strip = cv2.imdecode(np.frombuffer(page.screenshot(clip=clip), np.uint8),
                             cv2.IMREAD_COLOR)
        runs = _text_runs(strip)
        # the pixels: each label drawn apart from the others, inside its own box
        owners = [[i for i, b in enumerate(boxes) if b["x"] - left - 1 <= a and
                   z <= b["x"] + b["width"] - left + 1] for a, z in runs]
        assert all(len(o) == 1 for o in owners), (runs, boxes)
        assert sorted({o[0] for o in owners}) == list(range(len(boxes))), (runs, boxes)
        gaps = [b["x"] - (a["x"] + a["width"]) for a, b in zip(boxes, boxes[1:], strict=False)]
        assert min(gaps) > 0, boxes
    finally:
        for item in added:
            server.store.delete(item.id)


def test_the_pages_load_without_a_console_error(page, server) -> None:
    # every page's console said "Failed to load resource: 404 (Not Found)": /favicon.ico
    problems: list[str] = []

    def console(message) -> None:
        if message.type == "error":
            problems.append(message.text)

    def response(answer) -> None:
        if answer.status >= 400:
            problems.append(f"{answer.status} {answer.url}")
    page.on("console", console)
    page.on("response", response)
    try:
        for path in ("/", "/jobs", "/annotations"):
            _open(page, server, path)
            page.wait_for_timeout(800)
        page.goto(server.url.rstrip("/") + "/api-docs")
        page.locator("details").first.wait_for(timeout=10_000)
        page.wait_for_timeout(800)
    finally:
        page.remove_listener("console", console)
        page.remove_listener("response", response)
    assert problems == []
