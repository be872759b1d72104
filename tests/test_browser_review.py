"""The pages' frame fields in headless Chromium (the review of 2026-12-21): an emptied frame
field was sent as frame 0 (an annotation at a frame nobody chose) or as a request for
``/frames/`` (the viewer said "404: Not Found"), and a typo in a table cell cleared a range's
end (``Number("abc")`` is NaN, which JSON sends as null)."""

from __future__ import annotations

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


def test_the_api_page_lists_every_endpoint_offline(page, server) -> None:
    # the header's "API" went to FastAPI's /docs, whose Swagger UI loads from a CDN: blank
    # without the internet. Here nothing but the app's own address is reachable.
    import httpx2 as httpx

    host = server.url.rstrip("/")
    asked: list[str] = []

    def only_local(route) -> None:
        asked.append(route.request.url)
        if route.request.url.startswith(host):
            route.continue_()
        else:
            route.abort()

    page.route("**/*", only_local)
    try:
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
        jobs = page.locator("details", has=page.get_by_text("POST /api/jobs", exact=True))
        jobs.locator("summary").click()
        assert "kind *" in jobs.inner_text() and "409" in jobs.inner_text()
        assert all(url.startswith(host) for url in asked), asked
    finally:
        page.unroute("**/*")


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
