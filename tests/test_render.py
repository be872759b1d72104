"""Renderer and capture bundles: the 07_05 walk bundle, determinism, the CLI, bad bundles."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest
from vision_fixtures import read_video, walk_bundle, walk_camera, walk_landmarks

from gpdmgraph.cli import main
from gpdmgraph.errors import BundleError, CameraError
from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.observe import Observation
from gpdmgraph.vision.render import render_capture, render_frame


def test_walk_bundle_opens_with_opencv_and_truth_lies_on_the_body():
    path = walk_bundle()
    assert sorted(p.name for p in path.iterdir()) == [
        "background.png", "camera.json", "meta.json", "truth.npz", "video.mp4"]
    frames, _ = read_video(path / "video.mp4")
    assert len(frames) == 150 and all(f.shape == (480, 640, 3) for f in frames)
    bundle = CaptureBundle.open(path)
    assert len(bundle) == 150 and bundle.truth.markers.shape == (150, 15, 3)
    np.testing.assert_array_equal(bundle.truth.frames, np.arange(1, 300, 2))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))
    inside = []
    for t, frame in enumerate(frames):
        mask = Observation.from_frame(frame, bundle.background).foreground
        mask = cv2.dilate(mask.astype(np.uint8), kernel).astype(bool)
        px = np.rint(bundle.camera.project(bundle.truth.markers[t])).astype(int)
        ok = (px[:, 0] >= 0) & (px[:, 0] < 640) & (px[:, 1] >= 0) & (px[:, 1] < 480)
        inside.append(ok & mask[px[:, 1].clip(0, 479), px[:, 0].clip(0, 639)])
    assert np.mean(inside) >= 0.95
    meta = json.loads((path / "meta.json").read_text())
    assert meta["seed"] == 0 and meta["frames"] == [1, 299] and "noise_sigma" in meta["renderer"]


def test_rendering_is_deterministic_for_a_seed(tmp_path):
    a = CaptureBundle.open(walk_bundle(1, 12, 5))
    b = CaptureBundle.open(walk_bundle(1, 12, 7))
    shutil.copytree(walk_bundle(1, 12, 5), tmp_path / "copy")
    again = render_capture(walk_landmarks()[:12], walk_camera(), tmp_path / "again", seed=5)
    c = CaptureBundle.open(again)
    for t in (0, 11):
        np.testing.assert_array_equal(a.frame(t), c.frame(t))
        assert np.abs(a.frame(t).astype(int) - b.frame(t).astype(int)).mean() > 1.0
    np.testing.assert_array_equal(a.background, c.background)


def test_body_is_richer_than_the_cones_and_shaded():
    camera = walk_camera()
    background = np.full((480, 640, 3), 128.0, np.float32)
    image, silhouette = render_frame(walk_landmarks()[40], camera, background,
                                     np.random.default_rng(0))
    assert 3000 < silhouette.sum() < 30000
    body = image[silhouette].astype(float)
    # shading: many distinct tones on the body, not a flat fill per part
    assert len(np.unique(body.round(-1), axis=0)) > 40
    # hands and feet are drawn: the toes project onto the silhouette
    toe = np.rint(camera.project(walk_landmarks()[40, 18])).astype(int)
    assert silhouette[toe[1], toe[0]]


def test_render_command(tmp_path, capsys):
    out = tmp_path / "bundle"
    code = main(["render", "07_05", "--frames", "1:20", "--seed", "3", "--out", str(out),
                 "--json"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert result == {"frames": 20, "width": 640, "height": 480, "fps": 60.0,
                      "bundle": str(out)}
    bundle = CaptureBundle.open(out)
    assert len(bundle) == 20 and bundle.truth.extra["poses"].shape[0] == 20
    # --azimuth turns the camera about the path: at 90 it looks along the walk, so the walk
    # goes mostly in depth, at 0 (a side view) mostly across the image
    views = {}
    for azimuth in (0, 90):
        path = tmp_path / f"az{azimuth}"
        assert main(["render", "07_05", "--frames", "1:20", "--azimuth", str(azimuth),
                     "--out", str(path)]) == 0
        views[azimuth] = CaptureBundle.open(path)
    for azimuth, seen in views.items():
        depth = seen.camera.to_camera(seen.truth.root)[:, 2]
        across = seen.camera.project(seen.truth.root)[:, 0]
        moved_in_depth = abs(depth[-1] - depth[0]) > 200.0
        assert moved_in_depth == (azimuth == 90), (azimuth, depth[[0, -1]], across[[0, -1]])


def test_render_command_bad_input_exits_2(tmp_path, capsys):
    assert main(["render", "07_05", "--frames", "1:9999", "--out", str(tmp_path / "b")]) == 2
    assert "frames" in capsys.readouterr().err
    bad = tmp_path / "bad.amc"
    bad.write_text("not a motion\n")
    assert main(["render", str(bad), "--out", str(tmp_path / "c")]) == 2


def _copy(tmp_path):
    return shutil.copytree(walk_bundle(1, 12, 5), tmp_path / "bundle")


def test_bundle_without_background(tmp_path):
    path = _copy(tmp_path)
    (path / "background.png").unlink()
    with pytest.raises(BundleError, match="background.png"):
        CaptureBundle.open(path)


def test_video_that_does_not_open(tmp_path):
    path = _copy(tmp_path)
    (path / "video.mp4").write_bytes(b"\x00" * 1000)
    with pytest.raises(BundleError, match="video.mp4.*does not open"):
        CaptureBundle.open(path)


def test_frame_size_differing_from_the_camera(tmp_path):
    path = _copy(tmp_path)
    data = json.loads((path / "camera.json").read_text())
    data["width"], data["height"] = 320, 240
    (path / "camera.json").write_text(json.dumps(data))
    with pytest.raises(BundleError, match="640 x 480 differs from the camera's 320 x 240"):
        CaptureBundle.open(path)


def test_camera_with_non_invertible_K(tmp_path):
    path = _copy(tmp_path)
    data = json.loads((path / "camera.json").read_text())
    data["K"][0][0] = 0.0
    (path / "camera.json").write_text(json.dumps(data))
    with pytest.raises(CameraError, match="camera.json.*not invertible"):
        CaptureBundle.open(path)


def test_truth_of_the_wrong_length(tmp_path):
    path = _copy(tmp_path)
    with np.load(path / "truth.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["markers"] = arrays["markers"][:5]
    np.savez(path / "truth.npz", **arrays)
    with pytest.raises(BundleError, match="truth.npz.*'markers'"):
        CaptureBundle.open(path)
