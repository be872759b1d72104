"""A video uploaded as .avi or .mov is stored as the .mp4 a capture bundle reads, frame for frame
at its frame rate; one OpenCV cannot read, or that is cut short, is refused saying how to convert
it by hand. Before, the upload kept clip.avi as it came, and no bundle could use it."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from app_fixtures import HOST, PORT, make_state
from fastapi.testclient import TestClient
from vision_fixtures import read_video

from app.api import create_app
from app.convert import ConvertError, convert_to_mp4

FRAMES, FPS, SIZE = 30, 25.0, (64, 48)


def _video(path: Path, fourcc: str) -> list[np.ndarray]:
    """A small video whose frame i is black with a white square at x = i..i+15."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), FPS, SIZE)
    assert writer.isOpened()
    frames = []
    for i in range(FRAMES):
        image = np.zeros((SIZE[1], SIZE[0], 3), np.uint8)
        image[16:32, i:i + 16] = 255
        writer.write(image)
        frames.append(image)
    writer.release()
    return frames


def _square_x(frames: list[np.ndarray]) -> np.ndarray:
    """The bright square's left edge in each frame (its pixels' mean column minus 7.5)."""
    return np.array([np.nonzero(f[..., 1] > 128)[1].mean() - 7.5 for f in frames])


@pytest.fixture()
def client(tmp_path: Path):
    state = make_state(tmp_path / "data")
    with TestClient(create_app(state), base_url=f"http://{HOST}:{PORT}") as test_client:
        yield test_client
    state.jobs.shutdown()


def _upload(client: TestClient, name: str, content: bytes, **params):
    return client.post("/api/uploads", params={"dest": "mine", "kind": "video", **params},
                       files={"file": (name, content)})


@pytest.mark.parametrize("suffix, fourcc", [(".avi", "MJPG"), (".mov", "mp4v"),
                                            (".AVI", "XVID")])
def test_an_avi_or_mov_upload_becomes_the_same_frames_as_mp4(client, tmp_path, suffix,
                                                             fourcc) -> None:
    source = tmp_path / f"clip{suffix}"
    sent = _video(source, fourcc)
    answer = _upload(client, source.name, source.read_bytes())
    assert answer.status_code == 201, answer.text
    folder = tmp_path / "data/mine"
    assert answer.json() == {"path": "mine/clip.mp4", "bytes": (folder / "clip.mp4").stat().st_size,
                             "converted_from": source.name, "frames": FRAMES, "fps": FPS}
    assert [p.name for p in folder.iterdir()] == ["clip.mp4"]  # no original, no temporary
    frames, fps = read_video(folder / "clip.mp4")
    assert (len(frames), fps) == (FRAMES, FPS)
    assert np.abs(_square_x(frames) - _square_x(sent)).max() < 0.5  # in order, through codecs
    again = _upload(client, source.name, source.read_bytes())
    assert again.status_code == 409 and "clip.mp4 exists" in again.json()["detail"]
    replaced = _upload(client, source.name, source.read_bytes(), overwrite="true")
    assert replaced.status_code == 201


def test_an_unreadable_or_cut_video_is_refused_saying_how_to_convert(client, tmp_path) -> None:
    answer = _upload(client, "holiday.mov", b"not a video at all" * 100)
    assert answer.status_code == 422
    assert answer.json()["detail"] == (
        "holiday.mov: OpenCV cannot read it as a video; convert it yourself, e.g. ffmpeg -i "
        "holiday.mov -c:v mpeg4 -q:v 2 holiday.mp4")
    source = tmp_path / "cut.avi"
    _video(source, "MJPG")
    data = source.read_bytes()
    answer = _upload(client, "cut.avi", data[: len(data) // 2])
    assert answer.status_code == 422
    assert answer.json()["detail"].startswith("cut.avi: it says 30 frames and OpenCV reads ")
    assert [p.name for p in (tmp_path / "data/mine").iterdir()] == []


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
