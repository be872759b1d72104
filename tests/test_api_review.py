"""Job parameters a new user got wrong (the review of 2026-12-21) are refused before anything
starts, by a message that says what is wrong: a NaN frame rate was told it should be "less than
or equal to 240", and a reversed or 0-based frame range started a job that then failed saying
the frames "are outside" the take."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from app_fixtures import HOST, PORT, make_state
from fastapi.testclient import TestClient

from app.api import MAX_BODY_BYTES, create_app


@pytest.fixture()
def client(tmp_path: Path):
    state = make_state(tmp_path)
    with TestClient(create_app(state), base_url=f"http://{HOST}:{PORT}") as test_client:
        test_client.app_state = state
        yield test_client
    state.jobs.shutdown()


def _refused(client: TestClient, kind: str, params: dict) -> dict:
    # json.dumps writes NaN and Infinity as a browser's or Python's client may send them
    answer = client.post("/api/jobs", content=json.dumps({"kind": kind, "params": params}),
                         headers={"content-type": "application/json"})
    assert answer.status_code == 422, answer.text
    assert client.get("/api/jobs").json() == []  # nothing started
    (error,) = answer.json()["detail"]
    return error


@pytest.mark.parametrize("kind, params", [("render", {"mocap": "07_05"}),
                                          ("train", {"mocap": ["07_01"]})])
@pytest.mark.parametrize("fps", [float("nan"), float("inf")])
def test_a_frame_rate_that_is_not_a_number_is_said_so(client, kind, params, fps) -> None:
    error = _refused(client, kind, {**params, "fps": fps})
    assert error["loc"] == ["body", "params", "fps"]
    assert error["msg"] == "Input should be a finite number"


@pytest.mark.parametrize("kind, params", [("render", {"mocap": "07_05"}),
                                          ("train", {"mocap": ["07_01"]})])
@pytest.mark.parametrize("frames, why", [("5:2", "the first frame is after the last"),
                                         ("0:10", "frames are counted from 1")])
def test_a_frame_range_out_of_order_starts_no_job(client, kind, params, frames, why) -> None:
    error = _refused(client, kind, {**params, "frames": frames})
    assert error["loc"] == ["body", "params", "frames"]
    assert error["msg"] == f"frames {frames}: {why}"  # without pydantic's "Value error, "


def test_open_ended_and_ordered_ranges_still_start(client) -> None:
    for frames in ("2:5", "3:", ":4", "4:4"):
        answer = client.post("/api/jobs", json={"kind": "render", "params": {
            "mocap": "07_05", "frames": frames, "out": f"b/{frames.replace(':', '-')}"}})
        assert answer.status_code == 202, answer.text
        client.post(f"/api/jobs/{answer.json()['id']}/cancel")


def _annotation(note) -> bytes:
    return json.dumps({"run": "runs--r", "frame": 1, "label": "x", "note": note}).encode()


def test_a_request_body_over_the_limit_is_refused_unread(client) -> None:
    # a 60 MB annotation was read whole, and its 422 echoed all 60 MB back
    said = {"detail": "request body is larger than the limit of 1048576 bytes (files go to "
                      "POST /api/uploads)"}
    declared = client.post("/api/annotations", content=_annotation("a" * 2_000_000),
                           headers={"content-type": "application/json"})
    assert (declared.status_code, declared.json()) == (413, said)

    def chunks():  # no Content-Length: counted as it streams in
        yield b'{"run": "runs--r", "frame": 1, "label": "x", "note": "'
        for _ in range(30):
            yield b"a" * 100_000
        yield b'"}'

    streamed = client.post("/api/annotations", content=chunks(),
                           headers={"content-type": "application/json"})
    assert (streamed.status_code, streamed.json()) == (413, said)
    assert client.app_state.store.list() == []


def test_a_422_echoes_a_long_input_cut_short(client) -> None:
    answer = client.post("/api/annotations", content=_annotation("a" * 500_000),
                         headers={"content-type": "application/json"})
    assert answer.status_code == 422 and len(answer.content) < 1000, len(answer.content)
    (error,) = answer.json()["detail"]
    assert error["input"] == "a" * 200 + "… (500000 characters)"
    listed = client.post("/api/annotations", content=_annotation(["a"] * 1000),
                         headers={"content-type": "application/json"})
    (error,) = listed.json()["detail"]
    assert error["input"] == ["a"] * 20 + ["… 980 more items"]


@pytest.mark.parametrize("kind, params, take", [("render", {"mocap": "07_05"}, "07_05"),
                                                ("train", {"mocap": ["07_01", "07_02"]}, "07_01")])
def test_a_frame_rate_that_does_not_divide_the_takes_is_the_fps_fields_error(
        client, kind, params, take) -> None:
    error = _refused(client, kind, {**params, "fps": 50})
    # it was under mocap, in the library's words with the bundled file's absolute path:
    # ".../gpdmgraph/datasets/cmu/07_05.amc: cannot resample 120 fps to 50 fps: ..."
    assert error == {"loc": ["body", "params", "fps"], "type": "value_error",
                     "msg": f"50 fps does not divide {take}'s 120 fps; choose one that does "
                            "(e.g. 60 or 30)"}


def test_an_upload_keeps_its_own_larger_limit(client, tmp_path) -> None:
    video = tmp_path / "a.mp4"  # noise: 60 frames of it are 1.4 MB as mp4v
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 25.0, (320, 240))
    rng = np.random.default_rng(0)
    for _ in range(60):
        writer.write(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8))
    writer.release()
    size = video.stat().st_size
    assert size > MAX_BODY_BYTES  # over the limit of every other request
    answer = client.post("/api/uploads?dest=u", files={"file": ("a.mp4", video.read_bytes())})
    assert (answer.status_code, answer.json()) == (201, {"path": "u/a.mp4", "bytes": size})


def test_a_take_named_twice_starts_no_training(client) -> None:
    error = _refused(client, "train", {"mocap": ["07_01", "walk"]})
    assert error == {"loc": ["body", "params", "mocap"], "type": "value_error",
                     "msg": "07_01 and walk are the same take; give each take once"}


def test_bound_to_every_interface_the_scene_link_names_the_host_reached(tmp_path) -> None:
    # with --host 0.0.0.0 the pages' "Open 3D scene" went to http://0.0.0.0:8001/, which no
    # browser on another machine can open
    from app.security import SitePolicy

    state = make_state(tmp_path)
    state.scene_url, state.site = "http://0.0.0.0:8001/", SitePolicy("0.0.0.0", (8000, 8001))
    try:
        for reached, scene in (("http://192.168.1.20:8000", "http://192.168.1.20:8001/"),
                               ("http://127.0.0.1:8000", "http://127.0.0.1:8001/"),
                               ("http://[::1]:8000", "http://[::1]:8001/")):
            with TestClient(create_app(state), base_url=reached) as test_client:
                assert test_client.get("/api/config").json()["scene_url"] == scene, reached
    finally:
        state.jobs.shutdown()


def test_bound_to_one_address_the_scene_link_is_as_started(client) -> None:
    assert client.get("/api/config").json()["scene_url"] == f"http://{HOST}:8001/"


@pytest.mark.parametrize("kind, params, field, said", [
    ("track", {"bundle": ""}, "bundle", "required: this field is empty"),
    ("overlay", {"run": ""}, "run", "required: this field is empty"),
    ("train", {"mocap": ""}, "mocap", "required: give at least one (comma separated)"),
    ("train", {"mocap": " , "}, "mocap", "required: give at least one (comma separated)"),
])
def test_an_empty_required_field_says_it_is_required(client, kind, params, field, said) -> None:
    # the jobs page sends an empty field as "": it was told "String should have at least 1
    # character" or "List should have at least 1 item after validation, not 0"
    error = _refused(client, kind, params)
    assert (error["loc"], error["msg"]) == (["body", "params", field], said)
