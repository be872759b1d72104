"""The REST API, endpoint by endpoint, with FastAPI's test client; bad requests get a clear 4xx
and leave what is stored unchanged."""

from __future__ import annotations

import asyncio
import csv
import io
import json
import shutil
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import av
import httpx2 as httpx
import numpy as np
import pytest
import uvicorn
from app_fixtures import tiny_bvh
from fastapi.testclient import TestClient
from pydantic import BaseModel, Field

from app import pipeline
from app.api import AppState, create_app
from app.events import Event, EventHub, RunWatcher, connect
from app.job_kinds import job_kinds
from app.jobs import JobKind, JobManager
from app.routers import events as events_router
from app.runs import Registry
from app.store import AnnotationStore
from gpdmgraph import datasets
from gpdmgraph.graph import learn_graph
from gpdmgraph.graph.io import save_model
from gpdmgraph.graph.segment import SegmentSettings
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.track.filter import STAGES
from gpdmgraph.track.run import TrackingRun

FRAMES, PARTICLES = 30, 200
RUN_ID = "runs--small"


def make_small_run(data_dir: Path) -> str:
    """A small real run under ``data_dir``: a graph trained briefly on the bundled walk, a
    30-frame rendered capture of the test walk, tracked with 200 particles. Returns its id.

    The one place that builds the app tests' run (test_scene and test_browser import it).
    """
    pipeline.render(data_dir, "07_05", "bundles/small", frames=f"1:{FRAMES}")
    motion = datasets.load("07_01", fps=60)
    spec = FeatureSpec.fit([motion])
    graph = learn_graph(spec, [spec.encode(motion)], SegmentSettings(max_iter=20, n_rounds=1))
    (data_dir / "models").mkdir(parents=True, exist_ok=True)
    save_model(graph, data_dir / "models/small.gpdmgraph.npz")
    pipeline.track(data_dir, "bundles/small", "models/small.gpdmgraph.npz",
                   "runs/small.run.npz", "graph", particles=PARTICLES, seed=0)
    return RUN_ID


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("data")
    make_small_run(folder)
    return folder


class SlowParams(BaseModel):
    steps: int = Field(ge=1)


def slow_job(params: SlowParams, report) -> dict:
    """Report progress `steps` times, 20 ms apart."""
    import time

    for i in range(params.steps):
        report(i / params.steps, f"step {i}")
        time.sleep(0.02)
    return {"steps": params.steps}


SLOW = JobKind("Slow", SlowParams, slow_job)


def finished(client: TestClient, job: dict) -> dict:
    """The job's state once it has finished."""
    while job["state"] in ("queued", "running"):
        job = client.get(f"/api/jobs/{job['id']}").json()
    return job


@pytest.fixture()
def client(data_dir: Path, tmp_path: Path) -> TestClient:
    store = AnnotationStore(tmp_path / "annotations.sqlite")
    jobs = JobManager({"slow": SLOW, **job_kinds(data_dir)})
    state = AppState(data_dir, Registry(data_dir), store, jobs, scene_url="http://x:1/",
                     upload_limit_bytes=1000)
    with TestClient(create_app(state), base_url="http://127.0.0.1") as c:
        yield c
    jobs.shutdown()


def test_runs_list_summary_and_frames(client: TestClient) -> None:
    runs = client.get("/api/runs").json()
    assert [r["id"] for r in runs] == [RUN_ID]
    summary = client.get(f"/api/runs/{RUN_ID}").json()
    assert summary["frames"] == FRAMES and summary["particles"] == PARTICLES
    assert summary["method"] == "graph" and summary["has_truth"]
    assert len(summary["error_mm_per_frame"]) == FRAMES
    assert summary["mean_error_mm"] == pytest.approx(np.mean(summary["error_mm_per_frame"]))
    f0 = client.get(f"/api/runs/{RUN_ID}/frames/0").json()
    f9 = client.get(f"/api/runs/{RUN_ID}/frames/9", params={"particles": "true"}).json()
    assert f0["frame"] == 0 and len(f0["estimate"]["markers"]) == 15
    assert sum(f0["particles_per_space"]) == PARTICLES
    assert f0["estimate"]["markers"] != f9["estimate"]["markers"]
    assert len(f9["particles"]["weight"]) == PARTICLES
    assert sum(f9["particles"]["weight"]) == pytest.approx(1.0, abs=1e-3)
    err = np.linalg.norm(np.array(f9["estimate"]["markers"])
                         - np.array(f9["truth"]["markers"]), axis=1).mean()
    assert f9["error_mm"] == pytest.approx(err, rel=1e-3)
    assert list(f9["stage_seconds"]) == list(STAGES) == [
        "likelihood", "resampling", "inter_transition", "intra_transition", "mapping"]
    assert summary["stages"] == list(STAGES)
    assert "/api/runs/{run_id}/frames/{t}" in client.get("/openapi.json").json()["paths"]


@pytest.mark.parametrize("t", [-1, FRAMES, 10_000])
def test_frame_out_of_range(client: TestClient, t: int) -> None:
    response = client.get(f"/api/runs/{RUN_ID}/frames/{t}")
    assert response.status_code == 422
    assert "outside 0..29" in response.json()["detail"]


def test_unknown_ids(client: TestClient) -> None:
    for path in ("/api/runs/nope", "/api/runs/nope/frames/0", "/api/jobs/nope",
                 "/api/annotations/999", "/api/bundles/nope/frames/0",
                 "/api/runs/nope/export/markers.csv"):
        response = client.get(path)
        assert response.status_code == 404, path
        assert "unknown" in response.json()["detail"]
    assert client.delete("/api/annotations/999").status_code == 404
    assert client.patch("/api/annotations/999", json={"label": "x"}).status_code == 404


def test_models_bundles_and_video_frames(client: TestClient) -> None:
    assert [m["id"] for m in client.get("/api/models").json()] == ["models/small.gpdmgraph.npz"]
    bundles = client.get("/api/bundles").json()
    assert bundles[0]["id"] == "bundles/small" and bundles[0]["has_truth"]
    mocap = client.get("/api/mocap").json()
    assert {"id": "07_05", "bundled": True} in mocap
    assert [m for m in mocap if not m["bundled"]] == []
    jpeg = client.get("/api/bundles/bundles/small/frames/3")
    png = client.get("/api/runs/runs--small/video/3", params={"format": "png"})
    assert jpeg.headers["content-type"] == "image/jpeg" and jpeg.content[:2] == b"\xff\xd8"
    assert png.headers["content-type"] == "image/png" and png.content[:4] == b"\x89PNG"
    assert client.get("/api/bundles/bundles/small/frames/30").status_code == 422
    assert client.get("/api/bundles/bundles/small/frames/0",
                      params={"format": "gif"}).status_code == 422


def test_paths_outside_the_data_folder(client: TestClient) -> None:
    for bundle in ("..%2F..%2Fetc", "%2Fetc", "bundles%2F..%2F..%2F.."):
        response = client.get(f"/api/bundles/{bundle}/frames/0")
        assert response.status_code == 403, bundle
        assert "outside the data folder" in response.json()["detail"]
    response = client.post("/api/uploads", params={"dest": "../escape", "kind": "mocap"},
                           files={"file": ("a.bvh", b"HIERARCHY")})
    assert response.status_code == 403
    refused = client.post("/api/jobs", json={"kind": "render", "params": {
        "mocap": "07_05", "out": "../../outside", "frames": "1:2"}})
    assert refused.status_code == 403
    assert refused.json()["detail"][0]["loc"] == ["body", "params", "out"]
    assert "outside the data folder" in refused.json()["detail"][0]["msg"]
    assert client.get("/api/jobs").json() == []


def test_annotations_crud_and_exports(client: TestClient) -> None:
    a = client.post("/api/annotations", json={"run": RUN_ID, "frame": 4, "label": "foot strike",
                                             "note": "left"})
    assert a.status_code == 201
    b = client.post("/api/annotations", json={"run": RUN_ID, "frame": 10, "frame_end": 14,
                                             "label": "tracking lost"}).json()
    items = client.get("/api/annotations", params={"run": RUN_ID}).json()
    assert [(i["frame"], i["frame_end"], i["label"]) for i in items] == [
        (4, None, "foot strike"), (10, 14, "tracking lost")]
    assert client.get("/api/annotations", params={"run": "other"}).json() == []
    patched = client.patch(f"/api/annotations/{b['id']}", json={"note": "occluded arm",
                                                               "frame_end": 16}).json()
    assert patched["note"] == "occluded arm" and patched["frame_end"] == 16
    rows = list(csv.DictReader(io.StringIO(client.get("/api/exports/annotations.csv").text)))
    assert [r["label"] for r in rows] == ["foot strike", "tracking lost"]
    assert rows[1]["frame_end"] == "16" and rows[0]["frame_end"] == ""
    exported = json.loads(client.get("/api/exports/annotations.json").text)
    assert exported[1]["note"] == "occluded arm"
    assert client.delete(f"/api/annotations/{a.json()['id']}").status_code == 204
    assert [i["id"] for i in client.get("/api/annotations").json()] == [b["id"]]


@pytest.mark.parametrize("body, fragment", [
    ({"run": RUN_ID, "frame": 3}, "label"),
    ({"run": RUN_ID, "frame": -1, "label": "x"}, "frame"),
    ({"run": RUN_ID, "frame": "three", "label": "x"}, "frame"),
    ({"run": RUN_ID, "frame": 3, "label": ""}, "label"),
    ({"run": RUN_ID, "frame": 3, "label": "x" * 81}, "label"),
    ({"run": RUN_ID, "frame": 3, "label": "x", "colour": "red"}, "colour"),
    ({"run": RUN_ID, "frame": 30, "label": "x"}, "outside 0..29"),
    ({"run": RUN_ID, "frame": 5, "frame_end": 2, "label": "x"}, "frame_end"),
])
def test_malformed_annotations_change_nothing(client: TestClient, body: dict,
                                              fragment: str) -> None:
    kept = client.post("/api/annotations", json={"run": RUN_ID, "frame": 1, "label": "keep"})
    before = client.get("/api/annotations").json()
    response = client.post("/api/annotations", json=body)
    assert response.status_code == 422
    assert fragment in json.dumps(response.json()["detail"])
    bad_patch = client.patch(f"/api/annotations/{kept.json()['id']}", json={"frame": 99})
    assert bad_patch.status_code == 422 and "outside" in bad_patch.json()["detail"]
    assert client.get("/api/annotations").json() == before


def test_annotation_for_unknown_run(client: TestClient) -> None:
    response = client.post("/api/annotations", json={"run": "nope", "frame": 0, "label": "x"})
    assert response.status_code == 404 and "unknown run" in response.json()["detail"]
    assert client.get("/api/annotations").json() == []


def test_upload_limit_and_kinds(client: TestClient, data_dir: Path) -> None:
    ok = client.post("/api/uploads", params={"dest": "uploads", "kind": "mocap"},
                     files={"file": ("walk.bvh", tiny_bvh())})
    assert ok.status_code == 201
    assert ok.json() == {"path": "uploads/walk.bvh", "bytes": len(tiny_bvh())}
    big = client.post("/api/uploads", params={"dest": "uploads", "kind": "mocap"},
                      files={"file": ("big.bvh", b"x" * 5000)})
    assert big.status_code == 413 and "limit of 1000 bytes" in big.json()["detail"]
    assert (data_dir / "uploads/walk.bvh").read_bytes() == tiny_bvh()
    assert [p.name for p in (data_dir / "uploads").iterdir()] == ["walk.bvh"]
    wrong = client.post("/api/uploads", params={"dest": "uploads", "kind": "video"},
                        files={"file": ("clip.txt", b"abc")})
    assert wrong.status_code == 400 and "*.mp4" in wrong.json()["detail"]


def test_an_upload_never_replaces_a_file_unless_asked(client: TestClient, data_dir: Path) -> None:
    params = {"dest": "uploads/again", "kind": "mocap"}
    first = client.post("/api/uploads", params=params, files={"file": ("a.bvh", tiny_bvh(1))})
    assert first.status_code == 201
    target = data_dir / "uploads/again/a.bvh"
    second = client.post("/api/uploads", params=params, files={"file": ("a.bvh", tiny_bvh(2))})
    assert second.status_code == 409, second.text
    assert "a.bvh exists" in second.json()["detail"] and "overwrite" in second.json()["detail"]
    assert target.read_bytes() == tiny_bvh(1)
    asked = client.post("/api/uploads", params={**params, "overwrite": "true"},
                        files={"file": ("a.bvh", tiny_bvh(3))})
    assert asked.status_code == 201 and target.read_bytes() == tiny_bvh(3)
    (data_dir / "uploads/again/d.bvh").mkdir()
    folder = client.post("/api/uploads", params={**params, "overwrite": "true"},
                         files={"file": ("d.bvh", tiny_bvh())})
    assert folder.status_code == 409 and "is a folder" in folder.json()["detail"]
    assert sorted(p.name for p in target.parent.iterdir()) == ["a.bvh", "d.bvh"]  # no temp


def test_jobs_progress_cancel_and_errors(client: TestClient) -> None:
    job = client.post("/api/jobs", json={"kind": "slow", "params": {"steps": 3}})
    assert job.status_code == 202
    state = finished(client, job.json())
    assert state["state"] == "done" and state["result"] == {"steps": 3}
    assert state["progress"] == 1.0
    long = client.post("/api/jobs", json={"kind": "slow", "params": {"steps": 500}}).json()
    cancelled = client.post(f"/api/jobs/{long['id']}/cancel").json()
    assert cancelled["id"] == long["id"]
    cancelled = finished(client, cancelled)
    assert cancelled["state"] == "cancelled" and cancelled["progress"] < 1.0
    bake = client.post("/api/jobs", json={"kind": "bake", "params": {}})
    assert bake.status_code == 422 and bake.json()["detail"][0]["loc"] == ["body", "kind"]
    assert client.post("/api/jobs/nope/cancel").status_code == 404


def test_every_job_kind_has_a_form(client: TestClient) -> None:
    kinds = client.get("/api/jobs/kinds").json()
    assert {"render", "train", "track", "demo", "overlay", "slow"} <= set(kinds)
    track = kinds["track"]["schema"]
    assert track["required"] == ["bundle"]
    fields = track["properties"]
    assert fields["particles"]["default"] == 1000 and fields["particles"]["minimum"] == 10
    assert fields["method"]["enum"] == ["graph", "gpdm", "switching", "truth"]
    assert fields["bundle"]["x-choices"] == "bundles" and fields["overwrite"]["default"] is False
    assert all(f.get("description") for f in fields.values())
    assert kinds["track"]["title"] == "Track a capture" and kinds["track"]["doc"]


GOOD_TRACK = {"bundle": "bundles/small", "model": "models/small.gpdmgraph.npz", "particles": 50}


@pytest.mark.parametrize("change, field, status", [
    ({"particles": "many"}, "particles", 422),
    ({"particles": 5}, "particles", 422),
    ({"particles": 10**9}, "particles", 422),
    ({"particles": 1.5}, "particles", 422),
    ({"seed": -1}, "seed", 422),
    ({"method": "best"}, "method", 422),
    ({"colour": "red"}, "colour", 422),
    ({"bundle": None}, "bundle", 422),
    ({"bundle": "bundles/none"}, "bundle", 422),
    ({"bundle": "../.."}, "bundle", 403),
    ({"model": "models/none.gpdmgraph.npz"}, "model", 422),
    ({"model": None}, "model", 422),
    ({"out": "runs/x.npz"}, "out", 422),
    ({"out": "runs/small.run.npz"}, "out", 409),
])
def test_a_bad_job_parameter_is_refused_before_the_job_starts(
        client: TestClient, data_dir: Path, change: dict, field: str, status: int) -> None:
    before = sorted(p.name for p in (data_dir / "runs").iterdir())
    response = client.post("/api/jobs", json={"kind": "track",
                                              "params": {**GOOD_TRACK, **change}})
    assert response.status_code == status, response.json()
    detail = response.json()["detail"]
    assert detail[0]["loc"] == ["body", "params", field] and detail[0]["msg"]
    assert client.get("/api/jobs").json() == []
    assert sorted(p.name for p in (data_dir / "runs").iterdir()) == before


def test_job_outputs_are_never_overwritten_unless_asked(client: TestClient,
                                                        data_dir: Path) -> None:
    original = {suffix: (data_dir / f"runs/small{suffix}").read_bytes()
                for suffix in (".run.npz", ".run.json")}
    first = client.post("/api/jobs", json={"kind": "track", "params": GOOD_TRACK}).json()
    second = client.post("/api/jobs", json={"kind": "track", "params": GOOD_TRACK}).json()
    assert first["params"]["out"] == "runs/small-graph-seed0.run.npz"
    assert second["params"]["out"] == "runs/small-graph-seed0-2.run.npz"
    queued = client.post("/api/jobs", json={"kind": "track", "params": {
        **GOOD_TRACK, "out": "runs/small-graph-seed0-2.run.npz"}})
    assert queued.status_code == 409 and "queued job" in queued.json()["detail"][0]["msg"]
    done = [finished(client, j) for j in (first, second)]
    assert [j["state"] for j in done] == ["done", "done"], [j["error"] for j in done]
    assert done[0]["result"]["run"] == "runs--small-graph-seed0"
    assert done[0]["result"]["summary"] == "/api/runs/runs--small-graph-seed0"
    assert done[0]["result"]["url"] == "/?run=runs--small-graph-seed0"
    assert client.get(done[1]["result"]["summary"]).json()["particles"] == 50
    again = client.post("/api/jobs", json={"kind": "track", "params": {
        **GOOD_TRACK, "out": "runs/small.run.npz", "particles": 20, "overwrite": True}}).json()
    assert finished(client, again)["state"] == "done"
    assert client.get(f"/api/runs/{RUN_ID}").json()["particles"] == 20
    for suffix, content in original.items():  # both files: the pair stays whole
        (data_dir / f"runs/small{suffix}").write_bytes(content)
    for name in ("small-graph-seed0", "small-graph-seed0-2"):
        for suffix in (".run.npz", ".run.json"):
            (data_dir / "runs" / (name + suffix)).unlink()


def test_a_failed_job_says_why_in_one_line(client: TestClient, data_dir: Path) -> None:
    (data_dir / "models/broken.gpdmgraph.npz").write_bytes(b"not a model")
    shutil.copytree(data_dir / "bundles/small", data_dir / "bundles/broken")
    (data_dir / "bundles/broken/video.mp4").write_bytes(b"not a video")
    try:  # a model that is not one is refused before the job starts, under its field
        refused = client.post("/api/jobs", json={"kind": "track", "params": {
            **GOOD_TRACK, "model": "models/broken.gpdmgraph.npz"}})
        assert refused.status_code == 422
        (error,) = refused.json()["detail"]
        assert error["loc"] == ["body", "params", "model"]
        assert error["msg"].startswith("models/broken.gpdmgraph.npz is not a model this app "
                                       "can read: ")
        job = client.post("/api/jobs", json={"kind": "track", "params": {
            **GOOD_TRACK, "bundle": "bundles/broken"}})  # a video found broken as it runs
        assert job.status_code == 202
        failed = finished(client, job.json())
    finally:
        (data_dir / "models/broken.gpdmgraph.npz").unlink()
        shutil.rmtree(data_dir / "bundles/broken")
    assert failed["state"] == "failed"
    assert "\n" not in failed["error"] and "Traceback" not in failed["error"]
    assert failed["error"].startswith("bundles/broken"), failed["error"]
    assert not list((data_dir / "runs").glob("small-graph-seed0*"))


def test_exports_markers_and_overlay(client: TestClient) -> None:
    text = client.get(f"/api/runs/{RUN_ID}/export/markers.csv").text
    rows = list(csv.reader(io.StringIO(text)))
    assert len(rows) == FRAMES + 1 and len(rows[0]) == 3 + 45 + 45
    assert rows[0][:4] == ["frame", "frame_number", "error_mm", "pelvis_x"]
    assert client.get(f"/api/runs/{RUN_ID}/export/overlay.mp4").status_code in (200, 404)


def test_overlay_export_runs_as_a_job_with_progress(client: TestClient, data_dir: Path) -> None:
    (data_dir / "exports" / f"{RUN_ID}.overlay.mp4").unlink(missing_ok=True)
    missing = client.get(f"/api/runs/{RUN_ID}/export/overlay.mp4")
    assert missing.status_code == 404 and "POST" in missing.json()["detail"]
    job = client.post(f"/api/runs/{RUN_ID}/export/overlay")
    assert job.status_code == 202 and job.json()["kind"] == "overlay"
    seen = set()
    state = job.json()
    while state["state"] in ("queued", "running"):
        seen.add(round(state["progress"], 2))
        state = client.get(f"/api/jobs/{state['id']}").json()
    assert state["state"] == "done", state["error"]
    assert state["progress"] == 1.0 and state["message"] == f"drawing frame {FRAMES}/{FRAMES}"
    assert state["result"]["download"] == f"/api/runs/{RUN_ID}/export/overlay.mp4"
    assert state["result"]["url"] == state["result"]["download"]  # no REST address in tests
    video = client.get(state["result"]["download"])
    assert video.status_code == 200 and video.headers["content-type"] == "video/mp4"
    assert len(video.content) > 10_000
    with av.open(io.BytesIO(video.content)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264" and stream.format.name == "yuv420p"
        assert sum(1 for _ in container.decode(stream)) == FRAMES
    assert client.post("/api/runs/nope/export/overlay").status_code == 404


def test_pages_link_to_the_scene(client: TestClient) -> None:
    for page in ("/", "/jobs", "/annotations"):
        response = client.get(page)
        assert response.status_code == 200 and 'class="scene"' in response.text
    assert client.get("/api/config").json()["scene_url"] == "http://x:1/"
    assert client.get("/static/app.js").status_code == 200


def test_broken_run_files_get_a_clear_422(client: TestClient, data_dir: Path) -> None:
    good = (data_dir / "runs/small.run.npz").read_bytes()
    broken = data_dir / "runs/broken"
    broken.mkdir(exist_ok=True)
    (broken / "cut.run.npz").write_bytes(good[: len(good) // 2])
    try:
        listed = {r["id"] for r in client.get("/api/runs").json()}
        assert RUN_ID in listed
        r = client.get("/api/runs/runs--broken--cut")
        assert r.status_code == 422
        assert "truncated or corrupt" in r.json()["detail"]
        assert client.get(f"/api/runs/{RUN_ID}").status_code == 200
    finally:
        (broken / "cut.run.npz").unlink()
        broken.rmdir()


def _demo_client(data_dir: Path, tmp_path: Path) -> TestClient:
    state = AppState(data_dir, Registry(data_dir), AnnotationStore(tmp_path / "a.sqlite"),
                     JobManager({}))
    return TestClient(create_app(state), base_url="http://127.0.0.1")


def test_a_run_whose_summary_file_is_missing_or_another_runs_says_so(
        client: TestClient, data_dir: Path) -> None:
    """A crash between a run's two writes (the .run.npz, then the .run.json) leaves the pair
    half-written: the run is still served (its .run.npz is whole) and says what is wrong, and
    the run watcher notices the .run.json that appears or changes later."""
    hub = EventHub()
    watcher = RunWatcher(Registry(data_dir), hub)
    npz, summary = data_dir / "runs/half.run.npz", data_dir / "runs/half.run.json"
    TrackingRun.load(data_dir / "runs/small.run.npz").save(npz)  # a whole pair, as saved
    good = json.loads(summary.read_text())
    summary.unlink()  # ... then cut short before its second file
    try:
        assert watcher.check().data["added"] == ["runs--half"]

        def warning() -> str | None:
            (entry,) = [r for r in client.get("/api/runs").json() if r["id"] == "runs--half"]
            assert entry.get("error") is None and entry["frames"] == FRAMES
            return entry["warning"]
        assert "half.run.json is missing" in warning()
        assert client.get("/api/runs/runs--half/frames/3").status_code == 200
        summary.write_text(json.dumps({**good, "seed": good["seed"] + 1, "seconds": 0.5}))
        assert watcher.check().data["changed"] == ["runs--half"]
        said = warning()
        assert "half.run.json is not the summary of half.run.npz (seed, seconds differ)" in said
        summary.write_bytes(b"\x89PNG\x00")
        assert "half.run.json cannot be read" in warning()
        summary.write_text(json.dumps(good, indent=2) + "\n")
        assert warning() is None
        assert client.get(f"/api/runs/{RUN_ID}").json()["warning"] is None
    finally:
        npz.unlink()
        summary.unlink(missing_ok=True)


def test_the_demo_run_opens_with_its_capture_and_model(demo_data, tmp_path: Path) -> None:
    stored = json.loads(str(np.load(demo_data.run_file)["header"]))
    assert (stored["bundle"], stored["model"], stored["paths"]) == (
        "walking-test", "walking.gpdmgraph.npz", "run-file")
    with _demo_client(demo_data.data_dir, tmp_path) as client:
        summary = client.get(f"/api/runs/{demo_data.run_id}").json()
        assert summary["bundle"] == str(demo_data.data_dir / "demo/walking-test")
        assert summary["model"] == str(demo_data.data_dir / "demo/walking.gpdmgraph.npz")
        assert summary["frames"] == 30 and len(summary["error_mm_per_frame"]) == 30
        assert summary["warning"] is None  # its .run.json is the summary of its .run.npz
        frame = client.get(f"/api/runs/{demo_data.run_id}/video/29")
        assert frame.status_code == 200 and frame.content[:2] == b"\xff\xd8"


def test_a_moved_data_folder_keeps_its_runs_whole(demo_data, tmp_path: Path) -> None:
    moved = tmp_path / "elsewhere" / "data"
    shutil.copytree(demo_data.data_dir, moved)
    with _demo_client(moved, tmp_path) as client:
        summary = client.get(f"/api/runs/{demo_data.run_id}").json()
    assert summary["bundle"] == str(moved / "demo/walking-test")
    assert summary["model"] == str(moved / "demo/walking.gpdmgraph.npz")


@pytest.mark.parametrize("bundle, model", [
    ("gpdmgraph-data/demo/walking-test", "gpdmgraph-data/demo/walking.gpdmgraph.npz"),
    ("/home/someone/gpdmgraph-data/demo/walking-test", "/nowhere/demo/walking.gpdmgraph.npz"),
    ("demo/walking-test", "demo/walking.gpdmgraph.npz"),
])
def test_older_run_files_find_their_capture_and_model(demo_data, tmp_path: Path, bundle: str,
                                                      model: str) -> None:
    """Run files written before paths were stored relative to the run file: relative to the
    folder the command ran in, absolute on another machine, or relative to the data folder."""
    data = tmp_path / "data"
    shutil.copytree(demo_data.data_dir, data)
    npz = data / "demo" / "walking-graph.run.npz"
    with np.load(npz, allow_pickle=False) as loaded:
        arrays = {k: loaded[k] for k in loaded.files}
    header = json.loads(str(arrays["header"]))
    del header["paths"]
    header.update(bundle=bundle, model=model)
    np.savez(npz, **{**arrays, "header": np.array(json.dumps(header))})
    with _demo_client(data, tmp_path) as client:
        summary = client.get(f"/api/runs/{demo_data.run_id}").json()
    assert summary["bundle"] == str(data / "demo/walking-test")
    assert summary["model"] == str(data / "demo/walking.gpdmgraph.npz")


# -- live updates ------------------------------------------------------------------------------


def test_the_event_hub_numbers_keeps_and_delivers_events() -> None:
    hub = EventHub(history=3)
    seen: list[Event] = []
    unsubscribe = hub.subscribe(seen.append)
    hub.subscribe(lambda event: 1 / 0)  # a broken subscriber harms no one
    for i in range(4):
        hub.publish("jobs", "running", {"i": i})
    assert [e.id for e in seen] == [1, 2, 3, 4] and seen[2].data == {"i": 2}
    assert [e.id for e in hub.since(0)] == [2, 3, 4] and [e.id for e in hub.since(3)] == [4]
    unsubscribe()
    hub.publish("runs", "changed", {})
    assert len(seen) == 4 and hub.last_id == 5
    with pytest.raises(ValueError, match="unknown event topic"):
        hub.publish("weather", "sunny", {})


def test_annotations_jobs_and_runs_are_published(data_dir: Path, tmp_path: Path) -> None:
    hub = EventHub()
    store = AnnotationStore(tmp_path / "a.sqlite")
    jobs = JobManager({"slow": SLOW})
    connect(hub, store, jobs)
    events: list[Event] = []
    hub.subscribe(events.append)
    state = AppState(data_dir, Registry(data_dir), store, jobs, events=hub)
    with TestClient(create_app(state), base_url="http://127.0.0.1") as client:
        made = client.post("/api/annotations", json={"run": RUN_ID, "frame": 2,
                                                     "label": "foot strike"}).json()
        client.patch(f"/api/annotations/{made['id']}", json={"note": "left"})
        client.delete(f"/api/annotations/{made['id']}")
        finished(client, client.post("/api/jobs", json={"kind": "slow",
                                                        "params": {"steps": 2}}).json())
    jobs.shutdown()
    notes = [(e.action, e.data["note"]) for e in events if e.topic == "annotations"]
    assert notes == [("created", ""), ("updated", "left"), ("deleted", "left")]
    states = [e.action for e in events if e.topic == "jobs"]
    assert states[0] == "queued" and states[-1] == "done" and "running" in states

    watcher = RunWatcher(state.registry, hub)
    assert watcher.check() is None
    copy = data_dir / "runs" / "copy.run.npz"
    shutil.copy(data_dir / "runs/small.run.npz", copy)
    try:
        added = watcher.check()
        assert added.topic == "runs" and added.data == {
            "added": ["runs--copy"], "changed": [], "removed": []}
    finally:
        copy.unlink()
    assert watcher.check().data["removed"] == ["runs--copy"]


def test_every_copy_of_a_job_is_whole_and_its_revision_orders_it(data_dir: Path,
                                                                  tmp_path: Path) -> None:
    """The jobs page keeps the copy with the higher revision: revisions rise with every event,
    and a listing read at any moment (here on four threads while the job runs) is a whole copy
    of one revision, the same as the event of that revision."""
    hub = EventHub()
    store = AnnotationStore(tmp_path / "a.sqlite")
    jobs = JobManager({"slow": SLOW}, progress_interval_s=0.0)
    connect(hub, store, jobs)
    published: list[dict] = []
    hub.subscribe(lambda event: published.append(event.data) if event.topic == "jobs" else None)
    state = AppState(data_dir, Registry(data_dir), store, jobs, events=hub)
    listed: list[dict] = []
    with TestClient(create_app(state), base_url="http://127.0.0.1") as client:
        job = client.post("/api/jobs", json={"kind": "slow", "params": {"steps": 40}}).json()
        assert job["revision"] >= 1

        def poll() -> None:
            while jobs.get(job["id"]).state in ("queued", "running"):
                listed.extend(client.get("/api/jobs").json())
            listed.extend(client.get("/api/jobs").json())
        pollers = [threading.Thread(target=poll) for _ in range(4)]
        for poller in pollers:
            poller.start()
        for poller in pollers:
            poller.join(60)
        final = client.get(f"/api/jobs/{job['id']}").json()
    jobs.shutdown()
    revisions = [copy["revision"] for copy in published]
    assert revisions == sorted(set(revisions)) and len(revisions) == 43  # queued, running, 40, done
    assert [published[0]["state"], published[-1]["state"]] == ["queued", "done"]
    assert final == published[-1] and final["revision"] == revisions[-1]
    by_revision = {copy["revision"]: copy for copy in published}
    assert len(listed) > 4 and all(copy["revision"] in by_revision for copy in listed)
    for copy in listed:
        assert copy == by_revision[copy["revision"]], "a listing mixed two changes of a job"


def test_events_published_out_of_order_all_reach_the_stream() -> None:
    """Two threads publishing at once can hand the stream event 2 before event 1: both go
    out (a stream that skipped what is numbered below the last one sent lost event 1, and a
    job's end with it)."""
    hub = EventHub()

    async def two_events() -> list[str]:
        stream = events_router._stream(hub, {"jobs"}, hub.last_id)
        assert (await anext(stream)).startswith("retry:")  # subscribed from here on
        (deliver,) = hub._subscribers
        first = Event(1, "jobs", "failed", {"id": "a", "revision": 3})
        second = Event(2, "jobs", "queued", {"id": "b", "revision": 1})
        deliver(second)
        deliver(first)
        sent = [await anext(stream), await anext(stream)]
        hub.close()
        await stream.aclose()
        return sent

    sent = asyncio.run(two_events())
    assert [line.split("\n")[1] for line in sent] == [f"id: {hub.epoch}-2", f"id: {hub.epoch}-1"]


@contextmanager
def serving(state: AppState):
    """The app on a real uvicorn server (a free port, its own thread); yields its URL."""
    server = uvicorn.Server(uvicorn.Config(create_app(state), host="127.0.0.1", port=0,
                                           log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.02)
    port = server.servers[0].sockets[0].getsockname()[1]
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        state.events.close()
        server.should_exit = True
        thread.join(10)


def _read_events(lines, count: int) -> list[dict]:
    """The next ``count`` events of an event stream, as (event, id, data) dicts."""
    out, current = [], {}
    for line in lines:
        if not line:
            if "data" in current:
                out.append(current)
                if len(out) == count:
                    return out
            current = {}
        elif not line.startswith(":"):
            key, _, value = line.partition(": ")
            current[key] = json.loads(value) if key == "data" else value
    return out


def test_server_sent_events_reach_an_open_stream_and_resume(data_dir: Path,
                                                            tmp_path: Path) -> None:
    hub = EventHub()
    store = AnnotationStore(tmp_path / "a.sqlite")
    jobs = JobManager({})
    connect(hub, store, jobs)
    state = AppState(data_dir, Registry(data_dir), store, jobs, events=hub)
    with serving(state) as url, httpx.Client(base_url=url, timeout=10) as http:
        assert http.get("/api/events", params={"topics": "weather"}).status_code == 422
        with http.stream("GET", "/api/events", params={"topics": "annotations"}) as stream:
            assert stream.headers["content-type"].startswith("text/event-stream")
            lines = stream.iter_lines()
            assert next(lines) == "retry: 2000"
            first_id = next(lines).removeprefix("id: ")
            hub.publish("jobs", "running", {"id": "x"})  # another topic: filtered out
            made = http.post("/api/annotations", json={"run": RUN_ID, "frame": 3,
                                                       "label": "transition"}).json()
            (event,) = _read_events(lines, 1)
        assert event["event"] == "annotations" and event["data"]["action"] == "created"
        assert event["data"]["data"] == made and first_id.startswith(hub.epoch + "-")
        http.patch(f"/api/annotations/{made['id']}", json={"label": "foot strike"})
        http.delete(f"/api/annotations/{made['id']}")
        # reconnecting with the last id seen gets what was missed, in order
        with http.stream("GET", "/api/events", headers={"Last-Event-ID": event["id"]},
                         params={"topics": "annotations"}) as stream:
            missed = _read_events(stream.iter_lines(), 2)
        assert [(e["data"]["action"], e["data"]["data"]["label"]) for e in missed] == [
            ("updated", "foot strike"), ("deleted", "foot strike")]
        # an id from before a restart (another hub) gets everything the new one kept
        with http.stream("GET", "/api/events", headers={"Last-Event-ID": "0ther-99"},
                         params={"topics": "annotations"}) as stream:
            assert len(_read_events(stream.iter_lines(), 3)) == 3
    jobs.shutdown()
