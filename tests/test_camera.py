"""Camera: OpenCV-exact projection, camera.json round trip and validation, default placement."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from vision_fixtures import walk, walk_camera, walk_landmarks

from gpdmgraph.errors import CameraError
from gpdmgraph.vision.camera import Camera


def _distorted_camera() -> Camera:
    rvec = np.array([0.1, -0.4, 0.05])
    R = cv2.Rodrigues(rvec)[0]
    K = np.array([[770.0, 0.0, 318.0], [0.0, 765.0, 243.0], [0.0, 0.0, 1.0]])
    return Camera(640, 480, 60.0, K, R, np.array([120.0, -900.0, 4600.0]),
                  np.array([-0.21, 0.09, 0.0012, -0.0008, -0.01]))


def test_projection_matches_opencv_to_a_micro_pixel():
    camera = _distorted_camera()
    rng = np.random.default_rng(3)
    points = rng.uniform([-1500, 0, -1500], [1500, 1900, 1500], size=(500, 3))
    ours = camera.project(points)
    rvec = cv2.Rodrigues(camera.R)[0]
    ref = cv2.projectPoints(points, rvec, camera.t, camera.K, camera.dist)[0].reshape(-1, 2)
    assert np.abs(ours - ref).max() < 1e-6
    # any leading shape, and float32 for the likelihood's hot path
    assert camera.project(points.reshape(5, 100, 3)).shape == (5, 100, 2)
    single = camera.project(points.astype(np.float32))
    assert single.dtype == np.float32 and np.abs(single - ref).max() < 0.05


def test_camera_json_round_trips(tmp_path):
    camera = _distorted_camera()
    path = camera.save(tmp_path / "camera.json")
    back = Camera.load(path)
    for name in ("K", "R", "t", "dist"):
        np.testing.assert_array_equal(getattr(back, name), getattr(camera, name))
    assert (back.width, back.height, back.fps) == (640, 480, 60.0)
    np.testing.assert_allclose(back.center, -camera.R.T @ camera.t)


@pytest.mark.parametrize("key", ["width", "height", "fps", "K", "R", "t", "dist"])
def test_missing_key_is_named(tmp_path, key):
    data = _distorted_camera().to_dict()
    del data[key]
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(data))
    with pytest.raises(CameraError, match=f"missing key '{key}'") as info:
        Camera.load(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(("key", "value"), [("K", [[1, 0], [0, 1]]), ("t", "here"),
                                             ("dist", [0, 0, 0]), ("width", 64.5),
                                             ("fps", -1), ("R", [[1, 0, 0], [0, 2, 0], [0, 0, 1]])])
def test_malformed_key_is_named(tmp_path, key, value):
    data = _distorted_camera().to_dict()
    data[key] = value
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(data))
    with pytest.raises(CameraError, match=f"'{key}'"):
        Camera.load(path)


def test_non_invertible_K_and_bad_json(tmp_path):
    data = _distorted_camera().to_dict()
    data["K"] = [[0.0, 0.0, 320.0], [0.0, 0.0, 240.0], [0.0, 0.0, 1.0]]
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(data))
    with pytest.raises(CameraError, match="not invertible"):
        Camera.load(path)
    path.write_text("{\n  \"width\": 640,\n  oops")
    with pytest.raises(CameraError, match="not valid JSON") as info:
        Camera.load(path)
    assert info.value.line == 3


def test_default_placement_keeps_the_walk_in_view():
    camera = walk_camera()
    root = walk().root_positions
    assert (camera.width, camera.height) == (640, 480)
    assert camera.center[1] == pytest.approx(1500.0)
    distance = np.linalg.norm((camera.center - root.mean(axis=0))[[0, 2]])
    assert 4000.0 < distance < 5000.0
    pixels = camera.project(walk_landmarks())
    assert pixels[..., 0].min() > 0 and pixels[..., 0].max() < 640
    assert pixels[..., 1].min() > 0 and pixels[..., 1].max() < 480
    # the person is a sizeable part of the frame (HumanEva-like), not a speck
    height_px = pixels[:, 11, 1] - pixels[:, 2, 1]
    assert height_px.min() > 120.0
