"""A video uploaded as .avi or .mov is stored as the .mp4 a capture bundle reads, frame for frame
at its frame rate; one OpenCV cannot read, or that is cut short, is refused saying how to convert
it by hand. Before, the upload kept clip.avi as it came, and no bundle could use it.

The conversion is a background job (kind ``convert``), not part of the request: the upload
answers 202 with the job as soon as the file is received and its first frame read, the job
reports frames converted over frames declared, can be cancelled, and the .mp4 appears whole when
it is done; a failed or cancelled conversion leaves nothing in the folder. Before, the request
decoded and re-encoded every frame itself (minutes for a long video) and answered 201 at the end.
These run against a real server (uvicorn and viser on free ports) over HTTP."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import cv2
import httpx2 as httpx
import numpy as np
import pytest
from app_fixtures import start_server, tiny_bvh
from fastapi.testclient import TestClient
from pydantic import BaseModel
from vision_fixtures import read_video

from app import folders, upload_check
from app.api import AppState, create_app
from app.convert import ConvertError, convert_to_mp4
from app.guard import OutputGuard
from app.job_kinds import CONVERT_SHARE, job_kinds
from app.jobs import JobKind, JobManager
from app.runs import Registry
from app.store import AnnotationStore
from gpdmgraph import datasets
from gpdmgraph.vision.camera import Camera

FRAMES, FPS, SIZE = 30, 25.0, (64, 48)
LONG_FRAMES, LONG_SIZE = 3000, (320, 240)
"""A video whose conversion takes seconds here (1.5 s on one core, more under load)."""
JOB_TIMEOUT_S = 120.0


def _video(path: Path, fourcc: str, frames: int = FRAMES,
           size: tuple[int, int] = SIZE) -> list[np.ndarray]:
    """A small video whose frame i is black with a white square at x = i..i+15 (mod width)."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), FPS, size)
    assert writer.isOpened()
    out = []
    for i in range(frames):
        image = np.zeros((size[1], size[0], 3), np.uint8)
        x = i % (size[0] - 16)
        image[16:32, x:x + 16] = 255
        writer.write(image)
        out.append(image)
    writer.release()
    return out


def _square_x(frames: list[np.ndarray]) -> np.ndarray:
    """The bright square's left edge in each frame (its pixels' mean column minus 7.5)."""
    return np.array([np.nonzero(f[..., 1] > 128)[1].mean() - 7.5 for f in frames])


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    app = start_server(tmp_path_factory.mktemp("uploads") / "data")
    yield app
    app.stop()


@pytest.fixture()
def http(server):
    with httpx.Client(base_url=server.url, timeout=60) as client:
        yield client


def _upload(http, name: str, content: bytes, dest: str, **params):
    return http.post("/api/uploads", params={"dest": dest, "kind": "video", **params},
                     files={"file": (name, content)})


def _wait(http, job_id: str, timeout_s: float = JOB_TIMEOUT_S) -> dict:
    """The job's copy once it has ended (done, failed, cancelled)."""
    deadline = time.monotonic() + timeout_s
    while True:
        job = http.get(f"/api/jobs/{job_id}").json()
        if job["state"] not in ("queued", "running") or time.monotonic() > deadline:
            return job
        time.sleep(0.05)


def _names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize("suffix, fourcc", [(".avi", "MJPG"), (".mov", "mp4v"),
                                            (".AVI", "XVID")])
def test_an_avi_or_mov_upload_becomes_the_same_frames_as_mp4(server, http, tmp_path, suffix,
                                                             fourcc) -> None:
    source = tmp_path / f"clip{suffix}"
    sent = _video(source, fourcc)
    dest = f"mine{suffix[1:]}"
    answer = _upload(http, source.name, source.read_bytes(), dest)
    assert answer.status_code == 202, answer.text
    job = answer.json()
    assert job["kind"] == "convert" and job["state"] in ("queued", "running")
    assert answer.headers["location"] == f"/api/jobs/{job['id']}"
    assert job["params"]["out"] == f"{dest}/clip.mp4" and job["params"]["name"] == source.name
    done = _wait(http, job["id"])
    assert done["state"] == "done", done
    folder = server.data_dir / dest
    assert done["result"] == {"path": f"{dest}/clip.mp4",
                              "bytes": (folder / "clip.mp4").stat().st_size,
                              "converted_from": source.name, "frames": FRAMES, "fps": FPS}
    assert done["progress"] == 1.0
    assert _names(folder) == ["clip.mp4"]  # no original, no temporary
    frames, fps = read_video(folder / "clip.mp4")
    assert (len(frames), fps) == (FRAMES, FPS)
    assert np.abs(_square_x(frames) - _square_x(sent)).max() < 0.5  # in order, through codecs
    again = _upload(http, source.name, source.read_bytes(), dest)
    assert again.status_code == 409 and "clip.mp4 exists" in again.json()["detail"]
    assert _names(folder) == ["clip.mp4"]
    replaced = _upload(http, source.name, source.read_bytes(), dest, overwrite="true")
    assert replaced.status_code == 202
    assert _wait(http, replaced.json()["id"])["state"] == "done"
    assert _names(folder) == ["clip.mp4"]


def test_the_upload_answers_before_the_conversion_which_reports_and_can_be_cancelled(
        server, http, tmp_path) -> None:
    source = tmp_path / "long.avi"
    _video(source, "MJPG", LONG_FRAMES, LONG_SIZE)
    seen: list[dict] = []
    server.jobs.subscribe(lambda copy: seen.append(copy) if copy["kind"] == "convert" else None)
    folder = server.data_dir / "long"

    started = time.monotonic()
    answer = _upload(http, source.name, source.read_bytes(), "long")
    answered_s = time.monotonic() - started
    assert answer.status_code == 202, answer.text
    mine = answer.json()["id"]
    assert not (folder / "long.mp4").exists()  # not yet: the request did not convert it
    # another upload of that name while it converts: refused, its received file removed
    clash = _upload(http, source.name, source.read_bytes(), "long")
    assert clash.status_code == 409, clash.text
    assert "will be written by a queued job" in clash.json()["detail"]
    # and so is an .mp4 of that name, even with overwrite (the job would replace it, or fail)
    for overwrite in ("false", "true"):
        mp4 = _upload(http, "long.mp4", b"an mp4", "long", overwrite=overwrite)
        assert mp4.status_code == 409, mp4.text
        assert "will be written by a queued job" in mp4.json()["detail"]
    done = _wait(http, mine)
    assert done["state"] == "done", done
    job_s = done["finished"] - done["created"]
    assert answered_s < job_s, (answered_s, job_s)
    assert done["result"]["frames"] == LONG_FRAMES
    assert _names(folder) == ["long.mp4"]
    # progress: frames converted over frames declared, then the .mp4 checked, never back
    running = [c for c in seen if c["id"] == mine and c["state"] == "running" and c["message"]]
    assert running, seen
    progress = [c["progress"] for c in running]
    assert progress == sorted(progress) and 0 < progress[0] < CONVERT_SHARE and progress[-1] <= 1.0
    converting = [c for c in running if c["message"].startswith("converting frame ")]
    assert converting and converting[0]["message"].endswith(f"/{LONG_FRAMES}")
    done_frames = int(converting[0]["message"].split()[2].split("/")[0])
    assert converting[0]["progress"] == pytest.approx(CONVERT_SHARE * done_frames / LONG_FRAMES)

    # cancelled while it converts: no .mp4, no temporary file, no received upload
    again = _upload(http, "later.avi", source.read_bytes(), "long")
    assert again.status_code == 202
    job_id = again.json()["id"]
    deadline = time.monotonic() + JOB_TIMEOUT_S
    while http.get(f"/api/jobs/{job_id}").json()["progress"] == 0:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    assert http.post(f"/api/jobs/{job_id}/cancel").status_code == 200
    cancelled = _wait(http, job_id)
    assert cancelled["state"] == "cancelled" and cancelled["progress"] < CONVERT_SHARE, cancelled
    assert _names(folder) == ["long.mp4"]


def test_an_unreadable_video_is_refused_at_once_and_a_cut_one_fails_its_job(
        server, http, tmp_path) -> None:
    answer = _upload(http, "holiday.mov", b"not a video at all" * 100, "bad")
    assert answer.status_code == 422
    assert answer.json()["detail"] == (
        "holiday.mov: OpenCV cannot read it as a video; convert it yourself, e.g. ffmpeg -i "
        "holiday.mov -c:v mpeg4 -q:v 2 holiday.mp4")
    folder = server.data_dir / "bad"
    assert not folder.exists()  # nor the folder it was to go in
    source = tmp_path / "cut.avi"
    _video(source, "MJPG")
    data = source.read_bytes()
    answer = _upload(http, "cut.avi", data[: len(data) // 2], "bad")
    assert answer.status_code == 202, answer.text
    failed = _wait(http, answer.json()["id"])
    assert failed["state"] == "failed"
    assert failed["error"].startswith("cut.avi: it says 30 frames and OpenCV reads ")
    assert failed["error"].endswith("; convert it yourself, e.g. ffmpeg -i cut.avi -c:v mpeg4 "
                                    "-q:v 2 cut.mp4")
    assert not folder.exists()


LIMIT = 20_000
"""The upload limit of :func:`limited`: the test clip (14 kB as MJPG) fits, 21 kB does not."""


def _tree(data: Path) -> list[str]:
    """Every file and folder under ``data``, as paths relative to it."""
    return sorted(p.relative_to(data).as_posix() for p in data.rglob("*"))


@contextmanager
def _app(data: Path, extra: dict[str, JobKind] | None = None,
         limit: int = LIMIT) -> Iterator[TestClient]:
    """The app (TestClient) on ``data`` with an upload limit of ``limit`` bytes (20 kB), the
    app's job kinds and ``extra`` ones."""
    registry = Registry(data)
    store = AnnotationStore(data / "annotations.sqlite")
    jobs = JobManager({**job_kinds(data, registry), **(extra or {})},
                      guard=OutputGuard(data, registry, store.path).check)
    state = AppState(data, registry, store, jobs, upload_limit_bytes=limit)
    try:
        with TestClient(create_app(state), base_url="http://127.0.0.1") as client:
            yield client
    finally:
        jobs.shutdown()


@pytest.fixture()
def limited(tmp_path):
    """:func:`_app` on a data folder of its own, and that folder, which holds an empty folder
    ``kept``."""
    data = tmp_path / "data"
    (data / "kept").mkdir(parents=True)
    with _app(data) as client:
        yield client, data


@pytest.mark.parametrize("dest", ["new/deeper", "kept/inner"])
@pytest.mark.parametrize("name, content, kind, status, says", [
    ("big.bvh", b"x" * (LIMIT + 1000), "mocap", 413, "limit of 20000 bytes"),
    ("big.avi", b"x" * (LIMIT + 1000), "video", 413, "limit of 20000 bytes"),
    ("clip.txt", b"abc", "video", 400, "must be named *.mp4"),
    ("holiday.mov", b"not a video at all" * 100, "video", 422, "OpenCV cannot read it")])
def test_a_refused_upload_leaves_the_data_folder_as_it_was(limited, dest, name, content, kind,
                                                           status, says) -> None:
    client, data = limited
    before = _tree(data)
    answer = client.post("/api/uploads", params={"dest": dest, "kind": kind},
                         files={"file": (name, content)})
    assert answer.status_code == status and says in answer.json()["detail"], answer.text
    assert _tree(data) == before  # before, the folders made for dest stayed, empty
    stored = client.post("/api/uploads", params={"dest": dest, "kind": "mocap"},
                         files={"file": ("walk.bvh", tiny_bvh())})
    assert stored.status_code == 201  # the same dest, accepted: its folders are made
    assert _tree(data) == sorted({*before, *(f"{dest}/walk.bvh", dest, dest.split("/")[0])})


def _camera_json(**changes) -> bytes:
    """A bundle's camera.json (as ``gpdmgraph render`` writes it), with ``changes``."""
    camera = Camera.look_at(np.array([0.0, 1500.0, 4500.0]), np.zeros(3), 800.0, *SIZE, FPS)
    return json.dumps({**camera.to_dict(), **changes}).encode()


def _image(suffix: str) -> bytes:
    """An image as OpenCV writes it: a 64 x 48 frame of :func:`_video`, noise in its corner."""
    image = np.zeros((SIZE[1], SIZE[0], 3), np.uint8)
    image[:16, :16] = np.random.default_rng(0).integers(0, 256, (16, 16, 3), dtype=np.uint8)
    return cv2.imencode(suffix, image)[1].tobytes()


def _sized(data: bytes, width: int, height: int) -> bytes:
    """A PNG or JPEG whose header says ``width`` x ``height`` pixels."""
    if data.startswith(b"\x89PNG"):
        return data[:16] + width.to_bytes(4, "big") + height.to_bytes(4, "big") + data[24:]
    sof = data.index(b"\xff\xc0")
    return data[:sof + 5] + height.to_bytes(2, "big") + width.to_bytes(2, "big") + data[sof + 9:]


@pytest.mark.parametrize("dest", ["new/deeper", "kept"])
@pytest.mark.parametrize("name, kind, content, says", [
    ("camera.json", "camera", b"{}", "camera.json: missing key 'width'"),
    ("camera.json", "camera", b"width: 640", "camera.json:1: not valid JSON (Expecting value)"),
    ("camera.json", "camera", _camera_json(K=[[800, 0], [0, 800]]),
     "camera.json: key 'K' must be numbers of shape (3, 3)"),
    ("camera.json", "camera", _camera_json(fps=0), "camera.json: key 'fps' must be > 0, got 0"),
    ("clip.mp4", "video", b"not a video at all" * 100,
     "clip.mp4: OpenCV cannot read it as a video; convert it yourself, e.g. ffmpeg -i clip.mp4 "
     "-c:v mpeg4 -q:v 2 clip-mpeg4.mp4"),
    ("background.png", "image", b"GIF89a" + b"\x00" * 100,
     "background.png: not a PNG or JPEG image (no image header)"),
    ("background.png", "image", _sized(_image(".png"), 100_000, 10),
     "background.png: its header says 100000 x 10 pixels; an image is 1 to 16384 on a side"),
    ("photo.jpg", "image", _sized(_image(".jpg"), 64, 0),
     "photo.jpg: its header says 64 x 0 pixels; an image is 1 to 16384 on a side"),
    ("background.png", "image", _image(".png")[:-200],
     "background.png: OpenCV cannot decode the image (cut short or damaged?)")])
def test_an_upload_that_is_not_what_it_says_is_refused_keeping_nothing(
        limited, tmp_path, dest, name, kind, content, says) -> None:
    """Its content is checked by the reader that will use it before it is kept. Before, a
    garbage camera.json, .mp4 or image was stored (201) and only failed inside a later job."""
    client, data = limited
    good = tmp_path / name
    if kind == "video":
        _video(good, "mp4v")
    elif kind == "image":
        good.write_bytes(_image(good.suffix))
    else:
        good.write_bytes(_camera_json())
    before = _tree(data)
    answer = client.post("/api/uploads", params={"dest": dest, "kind": kind},
                         files={"file": (name, content)})
    assert (answer.status_code, answer.json()) == (422, {"detail": says})
    assert _tree(data) == before
    stored = client.post("/api/uploads", params={"dest": dest, "kind": kind},
                         files={"file": (name, good.read_bytes())})
    assert stored.status_code == 201, stored.text  # the real file is still accepted
    assert (data / dest / name).read_bytes() == good.read_bytes()
    kept = _tree(data)
    again = client.post("/api/uploads", params={"dest": dest, "kind": kind, "overwrite": "true"},
                        files={"file": (name, content)})
    assert (again.status_code, again.json()) == (422, {"detail": says})
    assert _tree(data) == kept and (data / dest / name).read_bytes() == good.read_bytes()


CMU_FILES = datasets.DATA_DIR / "cmu"
NO_SKELETON = ("07_01.amc: an AMC is read with its skeleton, and there is no 07.asf or 07_01.asf "
               "beside it; upload the skeleton to that folder first")


@pytest.mark.parametrize("name, content, says", [
    ("walk.bvh", b"HIERARCHY\n", "walk.bvh:1: the file ends at line 1 after HIERARCHY, before "
                                  "its ROOT (truncated?)"),
    ("walk.bvh", tiny_bvh().replace(b"Frames: 2", b"Frames: 3"),
     "walk.bvh:20: MOTION says 3 frames, the file has 2: it ends at line 20 (truncated?)"),
    ("walk.BVH", b"\x89PNG\r\n\x1a\n\x00\x00", "walk.BVH:3: binary data (a NUL byte): not a "
                                                "text mocap file"),
    ("07.asf", b"hello\n", "07.asf:1: no :bonedata section with bones: not an ASF file"),
    ("07_01.amc", b"1\nroot 1 2\n", "07_01.amc:2: bone 'root' has 2 values, the skeleton gives "
                                     "it 6 (the file ends there: cut short?)"),
    ("07_01.amc", b"1\ntail 1 2 3\n", "07_01.amc:2: bone 'tail' is not a bone with DOFs of "
                                       "skeleton mine/07.asf"),
    ("07_01.amc", (CMU_FILES / "07_01.amc").read_bytes(), NO_SKELETON)])
def test_a_mocap_upload_is_parsed_before_it_is_kept(tmp_path, name, content, says) -> None:
    """By the parser a training or render job reads it with; an AMC against the ASF beside it,
    uploaded first. Before, any bytes named .bvh, .asf or .amc were stored (201)."""
    data = tmp_path / "data"
    with _app(data, limit=8 << 20) as client:
        if name.endswith(".amc") and says != NO_SKELETON:
            skeleton = client.post("/api/uploads", params={"dest": "mine", "kind": "mocap"},
                                   files={"file": ("07.asf", (CMU_FILES / "07.asf").read_bytes())})
            assert skeleton.status_code == 201, skeleton.text
        before = _tree(data)
        answer = client.post("/api/uploads", params={"dest": "mine", "kind": "mocap"},
                             files={"file": (name, content)})
        assert (answer.status_code, answer.json()) == (422, {"detail": says})
        assert _tree(data) == before


def test_real_mocap_files_are_accepted_and_a_long_one_is_checked_in_its_start(tmp_path) -> None:
    data = tmp_path / "data"
    long = (CMU_FILES / "131_01.bvh").read_bytes()
    head, frames = long.split(b"Frame Time:")
    rows = frames.split(b"\n", 1)[1]
    copies = 2 * upload_check.HEAD_BYTES // len(rows) + 1  # its frames, again and again
    declared = long.count(b"\n", long.index(b"Frame Time:")) - 1
    longer = head.replace(f"Frames: {declared}".encode(), f"Frames: {declared * copies}".encode())
    assert longer != head
    longer += b"Frame Time:" + frames.split(b"\n", 1)[0] + b"\n" + rows * copies
    with _app(data, limit=16 << 20) as client:
        for name in ("07.asf", "07_01.amc", "131_01.bvh"):
            sent = (CMU_FILES / name).read_bytes()
            answer = client.post("/api/uploads", params={"dest": "cmu", "kind": "mocap"},
                                 files={"file": (name, sent)})
            assert (answer.status_code, answer.json()) == (201, {"path": f"cmu/{name}",
                                                                 "bytes": len(sent)})
            assert (data / "cmu" / name).read_bytes() == sent
        started = time.monotonic()
        answer = client.post("/api/uploads", params={"dest": "cmu", "kind": "mocap"},
                             files={"file": ("longer.bvh", longer)})
        took_s = time.monotonic() - started
        assert answer.status_code == 201, answer.text
        assert (data / "cmu/longer.bvh").stat().st_size == len(longer) > 2 * upload_check.HEAD_BYTES
    assert took_s < 30, took_s


def test_a_failed_conversion_leaves_the_data_folder_as_it_was(limited, tmp_path) -> None:
    client, data = limited
    source = tmp_path / "cut.avi"
    _video(source, "MJPG")
    cut = source.read_bytes()[: source.stat().st_size // 2]
    before = _tree(data)
    answer = client.post("/api/uploads", params={"dest": "new/deeper", "kind": "video"},
                         files={"file": ("cut.avi", cut)})
    assert answer.status_code == 202, answer.text
    assert answer.json()["params"]["made"] == ["new", "new/deeper"]
    failed = _wait(client, answer.json()["id"])
    assert failed["state"] == "failed" and "cut.avi: it says 30 frames" in failed["error"]
    assert _tree(data) == before  # before, new/deeper stayed, empty


class HoldParams(BaseModel):
    """No parameters: the job runs until the test lets it end."""


def test_a_conversion_finishes_while_a_long_job_runs(tmp_path) -> None:
    """Conversions have a worker of their own: an upload converts while a job of the main
    worker (where learning, rendering, tracking and exports run, one at a time) is running.
    Before, the conversion waited behind it, queued until it ended."""
    released = threading.Event()

    def hold(_params: HoldParams, report) -> dict:
        while not released.wait(0.01):
            report(0.5, "holding the main worker")
        return {"held": True}

    hold_kind = JobKind("Hold", HoldParams, hold)
    source = tmp_path / "clip.avi"
    sent = _video(source, "MJPG")
    data = tmp_path / "data"
    try:
        with _app(data, {"hold": hold_kind}) as client:
            kinds = client.app.state.gpdmgraph.jobs.kinds
            assert {kinds[k].lane for k in ("train", "track", "render", "demo", "overlay")} \
                == {hold_kind.lane}  # the hold stands for any of them
            long = client.post("/api/jobs", json={"kind": "hold", "params": {}}).json()
            deadline = time.monotonic() + JOB_TIMEOUT_S
            while client.get(f"/api/jobs/{long['id']}").json()["state"] != "running":
                assert time.monotonic() < deadline
                time.sleep(0.01)
            behind = client.post("/api/jobs", json={"kind": "hold", "params": {}}).json()
            answer = client.post("/api/uploads", params={"dest": "mine", "kind": "video"},
                                 files={"file": ("clip.avi", source.read_bytes())})
            assert answer.status_code == 202, answer.text
            converted = _wait(client, answer.json()["id"], timeout_s=30)
            assert converted["state"] == "done", converted  # before: still queued
            assert client.get(f"/api/jobs/{long['id']}").json()["state"] == "running"
            assert client.get(f"/api/jobs/{behind['id']}").json()["state"] == "queued"
            frames, fps = read_video(data / "mine/clip.mp4")
            assert (len(frames), fps) == (FRAMES, FPS)
            assert np.abs(_square_x(frames) - _square_x(sent)).max() < 0.5
            released.set()
            assert [_wait(client, j["id"])["state"] for j in (long, behind)] == ["done"] * 2
    finally:
        released.set()


def test_a_folder_another_upload_is_writing_in_is_not_removed(tmp_path) -> None:
    with folders.making(tmp_path / "a/b") as made:
        (tmp_path / "a/b/.upload-1").write_bytes(b"received")
    assert made == [tmp_path / "a", tmp_path / "a/b"]
    (tmp_path / "a/b/.upload-1").unlink()  # this upload's job ends, leaving nothing
    with folders.making(tmp_path / "a/b") as also:
        assert also == []  # a second upload into the same folder, not yet written
        folders.remove_empty(made)
        assert (tmp_path / "a/b").is_dir()  # kept for the second upload
        (tmp_path / "a/b/walk.bvh").write_bytes(b"HIERARCHY")
    folders.remove_empty(made)
    assert _tree(tmp_path) == ["a", "a/b", "a/b/walk.bvh"]
    (tmp_path / "a/b/walk.bvh").unlink()
    folders.remove_empty(made)
    assert _tree(tmp_path) == []
    with pytest.raises(RuntimeError), folders.making(tmp_path / "c/d"):
        raise RuntimeError("refused before it wrote anything")
    assert _tree(tmp_path) == []


def test_a_conversion_is_not_a_form_nor_a_job_a_request_may_start(http) -> None:
    assert "convert" not in http.get("/api/jobs/kinds").json()
    answer = http.post("/api/jobs", json={"kind": "convert", "params": {
        "received": "x/.upload-1.avi", "name": "x.avi", "out": "x/x.mp4"}})
    assert answer.status_code == 422
    (error,) = answer.json()["detail"]
    assert error["loc"] == ["body", "kind"] and "started by the app itself" in error["msg"]


def test_a_server_stopped_with_conversions_queued_leaves_no_received_file(tmp_path) -> None:
    source = tmp_path / "long.avi"
    _video(source, "MJPG", LONG_FRAMES, LONG_SIZE)
    app = start_server(tmp_path / "data")
    try:
        with httpx.Client(base_url=app.url, timeout=60) as http:
            ids = [_upload(http, f"v{i}.avi", source.read_bytes(), "q").json()["id"]
                   for i in range(2)]
        assert [app.jobs.get(i).state for i in ids][1] == "queued"
        assert len([n for n in _names(tmp_path / "data/q") if n.startswith(".upload-")]) == 2
    finally:
        app.stop()
    deadline = time.monotonic() + 30
    while (tmp_path / "data/q").exists() and time.monotonic() < deadline:
        time.sleep(0.05)  # the running one stops at its next progress report
    assert not (tmp_path / "data/q").exists()  # nor the folder the uploads made


def test_the_converted_video_keeps_to_the_limits(tmp_path) -> None:
    source = tmp_path / "clip.avi"
    _video(source, "MJPG")
    with pytest.raises(ConvertError, match="more than 10 frames"):
        convert_to_mp4(source, tmp_path / "a.mp4", "clip.avi", max_frames=10)
    with pytest.raises(ConvertError, match="over the upload limit of 100 bytes"):
        convert_to_mp4(source, tmp_path / "b.mp4", "clip.avi", max_bytes=100)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.avi"]
    (tmp_path / "c.mp4").write_bytes(b"there first")
    with pytest.raises(FileExistsError):
        convert_to_mp4(source, tmp_path / "c.mp4", "clip.avi")
    assert (tmp_path / "c.mp4").read_bytes() == b"there first"


def test_a_progress_that_raises_stops_the_conversion_leaving_nothing(tmp_path) -> None:
    source = tmp_path / "clip.avi"
    _video(source, "MJPG")
    told: list[tuple[int, int, str]] = []

    def progress(done: int, total: int, stage: str) -> None:
        told.append((done, total, stage))
        if done == 20:
            raise KeyboardInterrupt  # anything: a cancelled job raises its own

    with pytest.raises(KeyboardInterrupt):
        convert_to_mp4(source, tmp_path / "a.mp4", "clip.avi", progress=progress)
    assert told == [(10, FRAMES, "converting"), (20, FRAMES, "converting")]
    assert _names(tmp_path) == ["clip.avi"]
    told.clear()
    convert_to_mp4(source, tmp_path / "b.mp4", "clip.avi", progress=lambda *a: told.append(a))
    assert told == [(10, FRAMES, "converting"), (20, FRAMES, "converting"),
                    (30, FRAMES, "converting"), (10, FRAMES, "checking"),
                    (20, FRAMES, "checking"), (30, FRAMES, "checking")]
