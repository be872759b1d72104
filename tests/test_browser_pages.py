"""The REST server's pages in headless Chromium (Debian's, driven by Playwright) on the demo's
data folder: the exported overlay video plays (its time advances, its frames have pixels) and
every download link goes to the REST port."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from app_fixtures import start_server

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run",
        "--autoplay-policy=no-user-gesture-required"]

pytestmark = pytest.mark.browser

# Plays a video URL in a <video> element for about a second; returns how far its time went and
# the spread of one decoded frame's pixels (drawn into a canvas), or the media error.
PLAY_JS = """async (src) => {
  const video = document.createElement("video");
  video.muted = true; video.src = src; document.body.append(video);
  try { await video.play(); } catch (e) { return {error: String(e), code: video.error?.code}; }
  const start = video.currentTime;
  await new Promise((resolve) => setTimeout(resolve, 1000));
  video.pause();
  const canvas = document.createElement("canvas");
  canvas.width = video.videoWidth; canvas.height = video.videoHeight;
  const context = canvas.getContext("2d");
  context.drawImage(video, 0, 0);
  const data = context.getImageData(0, 0, canvas.width, canvas.height).data;
  let sum = 0, sq = 0, n = 0;
  for (let i = 0; i < data.length; i += 4) { const v = data[i + 1]; sum += v; sq += v * v; n++; }
  const mean = sum / n;
  return {advanced: video.currentTime - start, width: video.videoWidth,
          height: video.videoHeight, std: Math.sqrt(sq / n - mean * mean)};
}"""



def _live(page) -> None:
    """Wait until the page is ready: loaded, and its live feed open."""
    page.wait_for_function("document.body.dataset.live === 'open'", timeout=30_000)


LIVE_MS = 30_000
"""How long a change may take to reach an open page (the run watcher looks every second; a
loaded machine delays everything)."""
JOB_TIMEOUT_MS = 180_000
"""A job's first tracking compiles the likelihood kernels: minutes on a loaded machine."""


def _wait_for_job(locator, server) -> None:
    """Wait until ``locator`` (what a finished job shows) appears; say where the jobs are and
    what the page says if not."""
    try:
        locator.wait_for(timeout=JOB_TIMEOUT_MS)
    except Exception:
        jobs = [(j.kind, j.state, j.message, j.error) for j in server.jobs.list()]
        said = locator.page.locator("p.error").all_inner_texts()
        raise AssertionError(f"the job did not show as finished; jobs: {jobs}; the page "
                             f"says {said}") from None


@pytest.fixture(scope="module")
def data_dir(demo_data, tmp_path_factory) -> Path:
    """A copy of the demo's data folder (these tests add runs and exports to it)."""
    copy = tmp_path_factory.mktemp("pages") / "gpdmgraph-data"
    shutil.copytree(demo_data.data_dir, copy)
    return copy


@pytest.fixture(scope="module")
def server(data_dir):
    app = start_server(data_dir)
    yield app
    app.stop()


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: run ./scripts/test as root (it installs Debian's "
                    "chromium) or apt-get install chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        launched = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield launched
        launched.close()


def test_the_overlay_export_plays_in_the_browser(server, browser, demo_data,
                                                 data_dir) -> None:
    page = browser.new_page(viewport={"width": 1200, "height": 800})
    page.goto(server.url)
    row = page.locator("#runs tr", has_text=demo_data.run_id)
    row.get_by_role("button", name="overlay MP4").click()
    link = row.get_by_role("link", name="download overlay MP4")
    _wait_for_job(link, server)
    href = link.evaluate("a => a.href")
    rest = urlsplit(server.url)
    assert urlsplit(href).netloc == rest.netloc, f"{href} is not on the REST port"
    played = page.evaluate(PLAY_JS, href)
    assert "error" not in played, played
    assert played["advanced"] > 0.3, played
    camera = json.loads((data_dir / "demo/walking-test/camera.json").read_text())
    assert (played["width"], played["height"]) == (camera["width"], camera["height"])
    assert played["std"] > 10.0, f"the overlay frame is blank: {played}"
    job = [j for j in server.jobs.list() if j.kind == "overlay"][0]
    assert job.result["url"] == server.url.rstrip("/") + job.result["download"]
    for anchor in page.locator("a[href]").all():
        target = urlsplit(anchor.evaluate("a => a.href"))
        assert target.netloc in (rest.netloc, urlsplit(server.scene_url).netloc)
    page.close()


def test_a_job_form_refuses_a_bad_value_then_links_the_finished_run(server, browser,
                                                                    demo_data) -> None:
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    page.goto(server.url + "jobs?kind=render")
    _live(page)
    page.locator("#start[data-kind=render]").wait_for()
    page.get_by_role("tab", name="Track a capture").click()
    page.locator("#start[data-kind=track]").wait_for()
    particles = page.locator("#field-particles")
    assert particles.input_value() == "1000" and particles.get_attribute("min") == "10"
    assert page.locator("#field-method option").all_inner_texts() == [
        "graph", "gpdm", "switching", "truth"]
    bundles = page.locator("#field-bundle-list option").evaluate_all(
        "options => options.map(o => o.value)")
    assert "demo/walking-test" in bundles
    page.locator("#field-bundle").fill("demo/walking-test")
    page.get_by_role("tab", name="Track a capture").click()  # again: what is typed stays
    assert page.locator("#field-bundle").input_value() == "demo/walking-test"
    page.locator("#field-model").fill("demo/walking.gpdmgraph.npz")
    particles.fill("5")
    page.get_by_role("button", name="Start: Track a capture").click()
    message = page.locator("#field-particles-error")
    message.wait_for(state="visible")
    assert "greater than or equal to 10" in message.inner_text()
    assert page.locator("#error").inner_text().startswith("not started: 422")
    assert all(j.kind != "track" for j in server.jobs.list())

    particles.fill("50")
    page.locator("#field-seed").fill("3")
    page.get_by_role("button", name="Start: Track a capture").click()
    link = page.locator("#jobs a.run")
    _wait_for_job(link, server)
    run_id = "runs--walking-test-graph-seed3"
    assert link.inner_text() == f"run {run_id}"
    assert page.locator("#field-particles-error").inner_text() == ""
    link.click()
    page.wait_for_url(f"**/?run={run_id}")
    row = page.locator("#runs tr.highlight", has_text=run_id)
    row.wait_for()
    assert "50" in row.inner_text()
    assert page.locator("#run").input_value() == run_id
    page.close()


def _broken_bundle(data_dir: Path, name: str) -> Path:
    """A copy of the demo's capture whose video is not one: a track job of it starts (the
    bundle and model check out) and fails as it reads the video. (A broken model file, used
    here before, is now refused under its field before a job starts.)"""
    folder = data_dir / "bundles" / name
    shutil.copytree(data_dir / "demo/walking-test", folder)
    (folder / "video.mp4").write_bytes(b"not a video")
    return folder


def test_a_failed_job_shows_one_line(server, browser, data_dir) -> None:
    broken = _broken_bundle(data_dir, "broken")
    try:
        page = browser.new_page()
        # a link fills the form in (a finished training job links "track with it" so)
        page.goto(server.url + "jobs?kind=track&bundle=bundles/broken"
                               "&model=demo/walking.gpdmgraph.npz")
        _live(page)  # the form is built and the live feed open: the job's end will arrive
        assert page.locator("#field-bundle").input_value() == "bundles/broken"
        page.get_by_role("button", name="Start: Track a capture").click()
        failed = page.locator("#jobs tr[data-state=failed] td.result", has_text="bundles/broken")
        _wait_for_job(failed, server)
        text = failed.inner_text()
        assert "bundles/broken" in text and "\n" not in text and "Traceback" not in text
        assert str(data_dir) not in text  # the path as the form takes it
        page.close()
    finally:
        shutil.rmtree(broken)


def test_changes_appear_in_every_open_tab_without_a_reload(server, browser, data_dir,
                                                           demo_data) -> None:
    context = browser.new_context()
    mine, theirs, runs, jobs = (context.new_page() for _ in range(4))
    for page, path in ((mine, "annotations"), (theirs, "annotations"), (runs, ""),
                       (jobs, "jobs")):
        page.goto(server.url + path)
        _live(page)
    assert runs.locator("header .live").inner_text() == "● live"

    # an annotation added in one tab shows in the other
    mine.locator("#frame").fill("7")
    mine.locator("#label").fill("left heel strike")
    mine.get_by_role("button", name="Add").click()
    theirs.locator("#annotations td input[value='left heel strike']").wait_for(timeout=LIVE_MS)
    # a note being typed in the other tab (not saved yet) survives the live refresh
    row = theirs.locator("#annotations tr", has=theirs.locator(
        "input[value='left heel strike']"))
    note = row.locator("input[data-field=note]")
    note.click()
    note.press_sequentially("half typ")
    # one made by the 3D scene (it writes to the store directly) shows in both
    server.store.add({"run": demo_data.run_id, "frame": 9, "label": "from the scene"})
    for page in (mine, theirs):
        page.locator("#annotations td input[value='from the scene']").wait_for(timeout=LIVE_MS)
    assert note.input_value() == "half typ"
    assert note.evaluate("input => input === document.activeElement")
    note.press_sequentially("ed")  # the cursor stayed where it was
    note.press("Enter")
    theirs.locator("#annotations input[data-field=note][data-saved='half typed']").wait_for(
        timeout=LIVE_MS)
    assert [a.note for a in server.store.list(demo_data.run_id)
            if a.label == "left heel strike"] == ["half typed"]

    # a run file that appears in the data folder shows on the runs page
    shutil.copy(data_dir / "demo/walking-graph.run.npz", data_dir / "demo/copy.run.npz")
    runs.locator("#runs tr", has_text="demo--copy").wait_for(timeout=LIVE_MS)

    # a job started elsewhere shows on the jobs page, then its end
    started = server.jobs.start("overlay", {"run": demo_data.run_id})
    row = jobs.locator(f"#job-{started.id}")
    row.wait_for(timeout=LIVE_MS)
    _wait_for_job(jobs.locator(f"#job-{started.id}[data-state=done]"), server)
    assert "download video" in row.inner_text()
    context.close()
    (data_dir / "demo/copy.run.npz").unlink()


def test_the_scene_links_its_downloads_to_the_rest_port(server, browser, demo_data) -> None:
    """The overlay export started in the 3D scene (viser's port) links to the REST port."""
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.goto(f"{server.scene_url}?run={demo_data.run_id}&tab=Coach")
    page.get_by_text("Make overlay MP4").first.wait_for(timeout=60_000)
    page.get_by_text("Make overlay MP4").first.dispatch_event("click")
    link = page.get_by_role("link", name="download the overlay MP4")
    _wait_for_job(link, server)
    href = link.get_attribute("href")
    assert urlsplit(href).netloc == urlsplit(server.url).netloc, href
    page.goto(server.url + "static/style.css")  # the REST origin, so the frame can be read
    played = page.evaluate(PLAY_JS, href)
    assert "error" not in played and played["advanced"] > 0.3 and played["std"] > 10, played
    page.close()


# The rules by which the pages merge listings with live events, run in the page itself: the
# copy of higher revision wins whatever the order; an answer overtaken by a later one is dropped.
MERGE_RULES_JS = """async () => {
  const map = new Map();
  const kept = [keepNewer(map, {id: "a", revision: 5, state: "failed"}),
                keepNewer(map, {id: "a", revision: 2, state: "running"}),
                keepNewer(map, {id: "a", revision: 5, state: "running"}),
                keepNewer(map, {id: "b", revision: 1, state: "queued"}),
                keepNewer(map, {id: "b", revision: 3, state: "done"})];
  const waiting = [];
  const fetch = inOrder((n) => new Promise((resolve) => waiting.push(() => resolve(n))));
  const answers = [fetch(1), fetch(2), fetch(3)];
  waiting[1](); waiting[2](); waiting[0]();  // answers arrive as 2, 3, then the oldest
  const got = (await Promise.all(answers)).map((a) => a === inOrder.STALE ? "stale" : a);
  return {kept, a: map.get("a").state, b: map.get("b").state, got};
}"""


def test_the_pages_merge_rules(server, browser) -> None:
    page = browser.new_page()
    page.goto(server.url + "jobs")
    _live(page)
    assert page.evaluate(MERGE_RULES_JS) == {
        "kept": [True, False, False, True, True], "a": "failed", "b": "done",
        "got": ["stale", 2, 3]}
    page.close()


def test_a_listing_older_than_the_live_feed_never_sets_a_job_back(server, browser,
                                                                  data_dir) -> None:
    """The race CI met: a listing the server read while the job ran reaches the page after
    the job's end came over the live feed. Made to happen every time: the listing is held
    back and answered, after the end, with the job's first copy (the one the server
    published when it was queued, as a listing read then would have it)."""
    broken = _broken_bundle(data_dir, "late")
    copies: list[dict] = []
    unsubscribe = server.events.subscribe(
        lambda event: copies.append(event.data) if event.topic == "jobs" else None)
    try:
        page = browser.new_page()
        page.goto(server.url + "jobs?kind=track&bundle=bundles/late"
                               "&model=demo/walking.gpdmgraph.npz")
        _live(page)
        held = []  # the first listing asked for from here on; everything else goes through
        page.route("**/api/jobs", lambda route: held.append(route)
                   if route.request.method == "GET" and not held else route.continue_())
        page.evaluate("() => { window.listing = refresh(); }")
        page.get_by_role("button", name="Start: Track a capture").click()
        failed = page.locator("#jobs tr[data-state=failed] td.result", has_text="bundles/late")
        _wait_for_job(failed, server)
        (job_id,) = {c["id"] for c in copies
                     if c["params"].get("bundle") == "bundles/late"}
        first = next(c for c in copies if c["id"] == job_id)
        assert first["state"] == "queued" and len(held) == 1
        others = [j for j in server.jobs.snapshots() if j["id"] != job_id]
        held[0].fulfill(status=200, content_type="application/json",
                        body=json.dumps([first, *others]))
        page.evaluate("() => window.listing")
        row = page.locator(f"#job-{job_id}")
        assert row.get_attribute("data-state") == "failed"
        assert "bundles/late" in row.locator("td.result").inner_text()
        page.close()
    finally:
        unsubscribe()
        shutil.rmtree(broken)


def test_a_runs_listing_overtaken_by_a_later_one_is_dropped(server, browser, data_dir,
                                                            demo_data) -> None:
    """Two listings of the runs in flight, answered newest first: the table keeps the newer
    (it has the run that appeared in between)."""
    page = browser.new_page()
    page.goto(server.url)
    _live(page)
    held = []  # the first listing asked for from here on; the later ones go through
    page.route("**/api/runs", lambda route: route.continue_() if held else held.append(route))
    page.evaluate("() => { window.older = loadRuns(); }")
    copy = data_dir / "demo/later.run.npz"
    try:
        while not held:
            page.wait_for_timeout(20)
        older = held[0].fetch().json()
        shutil.copy(data_dir / "demo/walking-graph.run.npz", copy)
        page.evaluate("() => loadRuns()")
        page.locator("#runs tr", has_text="demo--later").wait_for(timeout=LIVE_MS)
        held[0].fulfill(status=200, content_type="application/json", body=json.dumps(older))
        page.evaluate("() => window.older")
        assert all(run["id"] != "demo--later" for run in older)
        assert page.locator("#runs tr", has_text="demo--later").count() == 1
    finally:
        page.unroute("**/api/runs")
        page.close()
        copy.unlink()


def test_the_scene_jobs_tab_shows_a_job_started_elsewhere(server, browser, demo_data) -> None:
    """A job started elsewhere (here: by the server, as the jobs page or a script would) shows
    in an open scene's Jobs tab while it runs and when it ends, with its download link; the
    finished job's progress bar is drawn in the done colour (pixels, not only the DOM)."""
    import cv2
    import numpy as np

    from app.panels.jobs import STATE_RGB

    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.goto(f"{server.scene_url}?run={demo_data.run_id}&tab=Jobs")
    page.get_by_role("tab", name="Jobs").wait_for(timeout=60_000)
    page.wait_for_function("""() => [...document.querySelectorAll('[role=tab]')].some(
        (t) => t.textContent.trim() === 'Jobs' && t.getAttribute('aria-selected') === 'true')""",
                           timeout=60_000)
    page.get_by_text("jobs page").first.wait_for(timeout=LIVE_MS)  # the tab's table is there
    started = server.jobs.start("overlay", {"run": demo_data.run_id, "overwrite": True})
    row = page.locator(f"tr[data-job='{started.id}']")
    row.wait_for(timeout=LIVE_MS)
    _wait_for_job(page.locator(f"tr[data-job='{started.id}'][data-state=done]"), server)
    table = row.locator("xpath=ancestor::table[1]")
    link = table.get_by_role("link", name="download video").first
    href = link.get_attribute("href")
    assert urlsplit(href).netloc == urlsplit(server.url).netloc, href
    done = tuple(int(STATE_RGB["done"][i:i + 2], 16) for i in (1, 3, 5))
    png = row.screenshot()
    image = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR).astype(int)
    near = np.abs(image - np.array(done[::-1])).max(axis=2) <= 30
    assert near.sum() > 200, f"the done bar is not drawn ({near.sum()} pixels of its colour)"
    page.close()


def test_an_uploaded_avi_converts_as_a_job_on_the_jobs_page_and_in_the_scene(
        server, browser, demo_data, tmp_path) -> None:
    """An .avi uploaded by a script (the REST API) is converted by a background job, which the
    jobs page and an open scene's Jobs tab show like any other, ending with the .mp4 it made.
    Before, the upload converted it inside the request and no page knew of it."""
    import cv2
    import httpx2 as httpx
    import numpy as np

    source = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(source), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    for i in range(30):
        image = np.zeros((48, 64, 3), np.uint8)
        image[16:32, i:i + 16] = 255
        writer.write(image)
    writer.release()
    jobs = browser.new_page(viewport={"width": 1400, "height": 900})
    jobs.goto(server.url + "jobs")
    _live(jobs)
    scene = browser.new_page(viewport={"width": 1400, "height": 1000})
    scene.goto(f"{server.scene_url}?run={demo_data.run_id}&tab=Jobs")
    scene.get_by_text("jobs page").first.wait_for(timeout=60_000)  # the tab's table is there
    answer = httpx.post(server.url + "api/uploads", params={"dest": "uploads", "kind": "video"},
                        files={"file": ("clip.avi", source.read_bytes())}, timeout=60)
    assert answer.status_code == 202, answer.text
    job_id = answer.json()["id"]
    said = "video uploads/clip.mp4 (30 frames at 25 fps, from clip.avi)"
    row = jobs.locator(f"#job-{job_id}[data-state=done]")
    _wait_for_job(row, server)
    assert row.locator("td").nth(1).inner_text() == "convert"
    assert row.locator("td.result").inner_text() == said
    tab = scene.locator(f"tr[data-job='{job_id}'][data-state=done]")
    _wait_for_job(tab, server)
    assert tab.locator("td").first.inner_text() == "convert"
    assert said in tab.locator("xpath=following-sibling::tr[1]").inner_text()
    assert (server.data_dir / "uploads/clip.mp4").is_file()
    jobs.close()
    scene.close()
