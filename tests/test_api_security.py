"""Regression tests of issue #14's API cases: other sites refused, hostile ids a 4xx, one bad
file breaks no listing, nothing a job or upload writes replaces a file in use, paths confined."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from app_fixtures import BUNDLE_ID, MODEL, RUN_ID, make_data, make_state, start_server
from fastapi.testclient import TestClient

from app.api import create_app

OWN = "http://127.0.0.1:8000"


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> Path:
    return make_data(tmp_path_factory.mktemp("made"))


@pytest.fixture()
def data(made: Path, tmp_path: Path) -> Path:
    folder = tmp_path / "data"
    shutil.copytree(made, folder)
    return folder


@pytest.fixture()
def client(data: Path):
    state = make_state(data)
    with TestClient(create_app(state), base_url=OWN) as c:
        yield c
    state.jobs.shutdown()


def _note(client: TestClient, **headers) -> object:
    return client.post("/api/annotations", json={"run": RUN_ID, "frame": 1, "label": "x"},
                       headers=headers)


# ---- other sites ------------------------------------------------------------------------------

@pytest.mark.parametrize("host", ["evil.example", "evil.example:8000", "127.0.0.1.evil.example",
                                  "", "[::2]:8000"])
def test_a_foreign_host_header_is_refused(client, host):
    response = client.get("/api/runs", headers={"host": host})
    assert response.status_code == 403 and "not this app's address" in response.json()["detail"]


@pytest.mark.parametrize("host", ["127.0.0.1:8000", "localhost:8000", "LOCALHOST", "[::1]:8000"])
def test_the_own_host_header_is_served(client, host):
    assert client.get("/api/runs", headers={"host": host}).status_code == 200


@pytest.mark.parametrize("headers", [
    {"origin": "http://evil.example"}, {"origin": "null"}, {"origin": "http://127.0.0.1:9999"},
    {"origin": "http://localhost.evil.example:8000"}, {"sec-fetch-site": "cross-site"},
    {"referer": "http://evil.example/page.html"}])
def test_a_state_change_from_another_site_is_refused(client, headers):
    assert _note(client, **headers).status_code == 403
    assert client.get("/api/annotations").json() == []


@pytest.mark.parametrize("origin", [OWN, "http://localhost:8001", "http://127.0.0.1:8001"])
def test_the_app_pages_and_scripts_may_change_state(client, origin):
    assert _note(client, origin=origin).status_code == 201
    assert _note(client).status_code == 201  # no Origin: curl or a script, not a web page


def test_a_cross_site_upload_cannot_overwrite_a_camera(client, data):
    before = (data / BUNDLE_ID / "camera.json").read_bytes()
    for dest in (BUNDLE_ID, "bundles/new"):
        response = client.post("/api/uploads", params={"dest": dest, "kind": "camera"},
                               files={"file": ("camera.json", b"{}")},
                               headers={"origin": "http://evil.example"})
        assert response.status_code == 403
    assert (data / BUNDLE_ID / "camera.json").read_bytes() == before
    assert not (data / "bundles/new").exists()


def test_a_cross_site_delete_keeps_the_annotation(client):
    item = _note(client).json()
    assert client.delete(f"/api/annotations/{item['id']}",
                         headers={"origin": "http://evil.example"}).status_code == 403
    assert client.get(f"/api/annotations/{item['id']}").status_code == 200


def test_the_scene_websocket_refuses_other_sites(data):
    """Both ports of a real server. viser has no handshake hook, so a scene websocket from
    another site (Origin or Host) is closed as it connects, with no session; the scene's own
    page gets one."""
    import viser
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    server = start_server(data, host="127.0.0.1")
    port, scene_port = server.port, server.viser_port
    scene = f"ws://127.0.0.1:{scene_port}/"
    protocol = [f"viser-v{viser.__version__}"]
    try:
        for options in ({"origin": "http://evil.example"},
                        {"additional_headers": {"Host": "evil.example"}}):
            with connect(scene, open_timeout=10, subprotocols=protocol, **options) as foreign:
                with pytest.raises(ConnectionClosed) as closed:
                    foreign.recv(timeout=10)  # closed before viser sent it anything
                assert closed.value.rcvd is not None and closed.value.rcvd.code == 1008
            assert not server.sessions
        with connect(scene, origin=f"http://127.0.0.1:{scene_port}", open_timeout=10,
                     subprotocols=protocol) as own:
            assert own.recv(timeout=10)  # the scene's own page is served viser's messages
        import httpx2 as httpx

        rest = f"http://127.0.0.1:{port}/api/annotations"
        assert httpx.post(rest, json={"run": "x", "frame": 0, "label": "a"},
                          headers={"origin": "http://evil.example"}).status_code == 403
        assert httpx.get(f"http://127.0.0.1:{port}/api/runs",
                         headers={"host": "evil.example"}).status_code == 403
    finally:
        server.stop()


# ---- hostile ids and bodies -------------------------------------------------------------------

@pytest.mark.parametrize("method", ["get", "patch", "delete"])
def test_an_id_above_int64_is_a_404(client, method):
    kwargs = {"json": {"label": "y"}} if method == "patch" else {}
    response = getattr(client, method)("/api/annotations/9223372036854775808", **kwargs)
    assert response.status_code == 404


@pytest.mark.parametrize("path", [
    "/api/bundles/bundles%00b/frames/0", "/api/runs/runs--r%00/frames/0",
    "/api/runs/%ED%A0%80", "/api/bundles/" + "a" * 5000 + "/frames/0", "/api/runs/" + "r" * 5000,
    "/api/jobs/" + "j" * 5000, "/api/bundles/" + "d/" * 300 + "x/frames/0"])
def test_hostile_ids_are_a_4xx(client, path):
    assert 400 <= client.get(path).status_code < 500


@pytest.mark.parametrize("params, name", [
    ({"dest": "up\x00loads", "kind": "mocap"}, b"a.bvh"),
    ({"dest": "uploads", "kind": "mocap"}, b"a\x00.bvh"),
    ({"dest": "x" * 5000, "kind": "mocap"}, b"a.bvh"),
    ({"dest": "uploads", "kind": "mocap"}, b"a" * 300 + b".bvh")])
def test_hostile_upload_names_are_a_4xx(client, data, params, name):
    """The file name goes raw into the multipart body (a client need not escape it)."""
    body = (b"--B\r\nContent-Disposition: form-data; name=\"file\"; filename=\"" + name +
            b"\"\r\nContent-Type: application/octet-stream\r\n\r\nHIERARCHY\r\n--B--\r\n")
    response = client.post("/api/uploads", params=params, content=body,
                           headers={"content-type": "multipart/form-data; boundary=B"})
    assert 400 <= response.status_code < 500, response.text
    assert not (data / "uploads").exists() or not any((data / "uploads").iterdir())


@pytest.mark.parametrize("body", [
    {"run": RUN_ID, "frame": 1, "label": "\ud800"}, {"run": RUN_ID, "frame": 1, "label": "ok",
                                                    "note": "lone \udfff"},
    {"run": RUN_ID, "frame": True, "label": "x"}, {"run": RUN_ID, "frame": 1.0, "label": "x"},
    {"run": RUN_ID, "frame": 1, "label": "a\x00b"}, {"run": "r" * 5000, "frame": 1, "label": "x"}])
def test_hostile_annotation_bodies_are_a_422(client, body):
    text = json.dumps(body)  # keeps lone surrogates as \ud800 escapes
    response = client.post("/api/annotations", content=text,
                           headers={"content-type": "application/json"})
    assert response.status_code == 422, response.text
    assert client.get("/api/annotations").json() == []


@pytest.mark.parametrize("raw", ['{"run": "runs--r", "frame": NaN, "label": "x"}',
                                 '{"run": "runs--r", "frame": Infinity, "label": "x"}',
                                 '{"run": "runs--r", "frame": 1e999, "label": "x"}'])
def test_non_finite_json_numbers_are_a_422(client, raw):
    response = client.post("/api/annotations", content=raw,
                           headers={"content-type": "application/json"})
    assert response.status_code == 422
    item = _note(client).json()
    patched = client.patch(f"/api/annotations/{item['id']}", content='{"frame": NaN}',
                           headers={"content-type": "application/json"})
    assert patched.status_code == 422


@pytest.mark.parametrize("topics", ["weather", "runs,\x00", "r" * 5000, "%ED%A0%80"])
def test_hostile_event_topics_are_a_4xx(client, topics):
    query = topics if "%" in topics else None
    response = (client.get(f"/api/events?topics={query}") if query else
                client.get("/api/events", params={"topics": topics}))
    assert 400 <= response.status_code < 500


# ---- one bad file breaks no one ---------------------------------------------------------------

def _bad_run(data: Path, name: str, header: dict | None = None, **arrays) -> None:
    with np.load(data / "runs/r.run.npz") as stored:
        content = {k: stored[k] for k in stored.files}
    if header:
        content["header"] = np.array(json.dumps({**json.loads(str(content["header"])),
                                                 **header}))
    content.update(arrays)
    np.savez(data / "runs" / f"{name}.run.npz", **content)


def test_a_bad_run_is_an_entry_with_its_error(client, data):
    _bad_run(data, "abc", {"frames": "abc"})
    with np.load(data / "runs/r.run.npz") as stored:
        _bad_run(data, "negative", particles_space=stored["particles_space"] - 3)
    listing = client.get("/api/runs")
    assert listing.status_code == 200
    by_id = {entry["id"]: entry for entry in listing.json()}
    assert "frames" in by_id["runs--abc"]["error"] and "particles_space" in \
        by_id["runs--negative"]["error"]
    assert by_id[RUN_ID]["frames"] == 12 and "error" not in by_id[RUN_ID]
    assert client.get("/api/runs/runs--negative/frames/0").status_code == 422
    assert client.get(f"/api/runs/{RUN_ID}/frames/0").status_code == 200


def test_a_bad_bundle_and_model_are_entries_with_their_error(client, data):
    shutil.copytree(data / BUNDLE_ID, data / "bundles/binary")
    (data / "bundles/binary/meta.json").write_bytes(b"\xff\x00" * 50)
    shutil.copytree(data / BUNDLE_ID, data / "bundles/deep")
    (data / "bundles/deep/camera.json").write_bytes(b"[" * 100_000)
    (data / "models/cut.gpdmgraph.npz").write_bytes((data / MODEL).read_bytes()[:300])
    (data / "models/text.gpdmgraph.npz").write_bytes(b"HIERARCHY\nROOT Hips\n")
    bundles = {b["id"]: b for b in client.get("/api/bundles").json()}
    assert "not UTF-8" in bundles["bundles/binary"]["error"]
    assert "nested too deeply" in bundles["bundles/deep"]["error"]
    assert "error" not in bundles[BUNDLE_ID] and bundles[BUNDLE_ID]["has_truth"]
    models = {m["id"]: m for m in client.get("/api/models").json()}
    assert "truncated or corrupt" in models["models/cut.gpdmgraph.npz"]["error"]
    # it said "truncated or corrupt (Cannot load file containing pickled data ...)"
    assert models["models/text.gpdmgraph.npz"]["error"].endswith(
        "text.gpdmgraph.npz: not a model file: not an npz archive (a model is "
        "NAME.gpdmgraph.npz, written by 'gpdmgraph train')")
    assert models[MODEL]["method"] == "gpdm" and "error" not in models[MODEL]


# ---- no data loss -----------------------------------------------------------------------------

def test_no_upload_or_job_replaces_the_annotation_database(client, data):
    item = _note(client).json()
    before = (data / "annotations.sqlite").read_bytes()
    upload = client.post("/api/uploads", params={"dest": "annotations.sqlite", "kind": "mocap"},
                         files={"file": ("a.bvh", b"HIERARCHY")})
    assert upload.status_code == 409
    for out in ("annotations.sqlite", "annotations.sqlite-wal"):
        job = client.post("/api/jobs", json={"kind": "train", "params": {
            "mocap": ["07_01"], "out": out, "overwrite": True}})
        assert job.status_code in (409, 422), job.text
    camera = (data / BUNDLE_ID / "camera.json").read_bytes()
    upload = client.post("/api/uploads", params={"dest": ".", "kind": "camera"},
                         files={"file": ("x.sqlite.json", camera)})
    assert upload.status_code == 201  # a new file of a name that only looks alike is fine
    assert (data / "annotations.sqlite").read_bytes() == before
    assert client.get(f"/api/annotations/{item['id']}").status_code == 200


def test_no_job_or_upload_replaces_a_file_a_run_uses(client, data):
    model, camera = (data / MODEL).read_bytes(), (data / BUNDLE_ID / "camera.json").read_bytes()
    train = client.post("/api/jobs", json={"kind": "train", "params": {
        "mocap": ["07_01"], "out": MODEL, "overwrite": True}})
    assert train.status_code == 409 and "model of run" in train.text
    render = client.post("/api/jobs", json={"kind": "render", "params": {
        "mocap": "07_05", "out": BUNDLE_ID, "overwrite": True}})
    assert render.status_code == 409 and "capture bundle of run" in render.text
    upload = client.post("/api/uploads", params={"dest": BUNDLE_ID, "kind": "camera"},
                         files={"file": ("camera.json", b"{}")})
    assert upload.status_code == 409
    assert (data / MODEL).read_bytes() == model
    assert (data / BUNDLE_ID / "camera.json").read_bytes() == camera


# ---- paths confined to the data folder --------------------------------------------------------

def test_symlinks_out_of_the_data_folder_are_not_listed_or_served(client, data, tmp_path):
    outside = tmp_path / "outside"
    shutil.copytree(data / "runs", outside / "runs")
    shutil.copytree(data / BUNDLE_ID, outside / "bundle")
    (data / "linked-runs").symlink_to(outside / "runs", target_is_directory=True)
    (data / "bundles/linked").symlink_to(outside / "bundle", target_is_directory=True)
    shutil.copytree(data / BUNDLE_ID, data / "bundles/half")
    (data / "bundles/half/video.mp4").unlink()
    (data / "bundles/half/video.mp4").symlink_to(outside / "bundle/video.mp4")
    ids = [r["id"] for r in client.get("/api/runs").json()]
    assert ids == [RUN_ID]
    assert "bundles/linked" not in [b["id"] for b in client.get("/api/bundles").json()]
    assert client.get("/api/bundles/bundles/linked/frames/0").status_code == 403
    assert client.get("/api/bundles/bundles/half/frames/0").status_code == 403
    assert client.get(f"/api/bundles/{BUNDLE_ID}/frames/0").status_code == 200


def test_an_absolute_path_in_a_run_header_serves_nothing_outside(client, data, tmp_path):
    outside = tmp_path / "elsewhere"
    shutil.copytree(data / BUNDLE_ID, outside)
    _bad_run(data, "absolute", {"bundle": str(outside), "paths": None})
    run = client.get("/api/runs/runs--absolute").json()
    assert run["bundle"] is None
    assert client.get("/api/runs/runs--absolute/video/0").status_code == 404
    assert client.get(f"/api/runs/{RUN_ID}/video/0").status_code == 200


def test_a_bundle_interrupted_while_rendering_is_not_listed(client, data):
    """A bundle appears whole or not at all: a render that dies midway (a new bundle, or one
    rendered again over an old copy) leaves a folder that is neither listed nor opened."""
    from gpdmgraph import datasets
    from gpdmgraph.errors import BundleError
    from gpdmgraph.track.capture import render_motion
    from gpdmgraph.vision.bundle import CaptureBundle

    def crash(done: int) -> None:
        if done == 3:
            raise KeyboardInterrupt

    motion = datasets.load("07_05", fps=60).select(1, 6)
    shutil.copytree(data / BUNDLE_ID, data / "bundles/again")
    for name in ("bundles/new", "bundles/again"):
        with pytest.raises(KeyboardInterrupt):
            render_motion(motion, data / name, seed=0, progress=crash)
        with pytest.raises(BundleError, match="has no (video.mp4|camera.json)"):
            CaptureBundle.open(data / name)
    assert [b["id"] for b in client.get("/api/bundles").json()] == [BUNDLE_ID]


def test_a_port_taken_while_the_test_server_starts_is_chosen_again(data, monkeypatch):
    """start_server (the browser tests' server): a port another run on the machine took
    between its choice and the bind makes the server refuse ("--port", nothing started); the
    helper chooses again."""
    import socket

    import app_fixtures
    import httpx2 as httpx

    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    busy = taken.getsockname()[1]
    chosen = iter([busy, app_fixtures.free_port()])
    real = app_fixtures.free_port
    monkeypatch.setattr(app_fixtures, "free_port", lambda: next(chosen, None) or real())
    try:
        server = app_fixtures.start_server(data)
        try:
            assert busy not in (server.port, server.viser_port)
            assert httpx.get(server.url + "api/runs", timeout=10).status_code == 200
        finally:
            server.stop()
    finally:
        taken.close()
