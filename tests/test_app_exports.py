"""The overlay MP4 a coach is sent: the truth stays visible under the tracked body, and the
video itself says which colour is which and what frame it is (it has no page around it)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from app_fixtures import RUN_ID, make_data
from vision_fixtures import read_video

from app.exports import overlay_video
from app.geometry import cone_polygons
from app.runs import Registry
from gpdmgraph.vision.body import BodyModel


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple:
    """(run, source frames RGB, overlay frames BGR, body) of the 12-frame fixture run."""
    data = make_data(tmp_path_factory.mktemp("data"))
    registry = Registry(data)
    run = registry.run(RUN_ID)
    video = registry.video(run.bundle_path)
    out = overlay_video(run, video, data / "o.mp4")
    frames, _ = read_video(out)
    source = [video.image(t) for t in range(video.n_frames)]
    return run, source, frames, BodyModel.from_markers(run.truth), video.bundle.camera


def _mask(body, camera, markers, shape) -> np.ndarray:
    mask = np.zeros(shape[:2], np.uint8)
    quads = np.round(cone_polygons(body, camera, markers)).astype(np.int32)
    cv2.fillPoly(mask, list(quads), 1)
    return mask


def test_every_frame_is_written(exported) -> None:
    run, source, frames, _, _ = exported
    assert len(frames) == run.n_frames == len(source) == 12


def test_the_truth_shows_through_where_the_bodies_overlap(exported) -> None:
    # The tracked body was filled orange at 45 % over the truth at 35 %: where they overlap
    # (most of the body, the run tracks well) the truth was hidden. Now the truth is filled and
    # the tracked body outlined, as in the Coach tab: the overlap is tinted green.
    run, source, frames, body, camera = exported
    kernel = np.ones((7, 7), np.uint8)
    shifts = []
    for t in (0, 5, 11):
        truth = _mask(body, camera, run.truth[t], frames[t].shape)
        tracked = _mask(body, camera, run.arrays["estimate_markers"][t], frames[t].shape)
        inside = cv2.erode(truth & tracked, kernel).astype(bool)  # away from every outline
        assert inside.sum() > 200, inside.sum()
        delta = frames[t][inside].astype(float) - source[t][inside][:, ::-1].astype(float)
        b, g, r = delta.mean(axis=0)
        shifts.append(g - r)
    assert min(shifts) > 40.0, shifts  # the truth's green, not the tracked body's orange


def test_the_tracked_body_is_drawn_in_orange_outlines(exported) -> None:
    run, _, frames, body, camera = exported
    t = 6
    tracked = _mask(body, camera, run.arrays["estimate_markers"][t], frames[t].shape)
    edge = (cv2.dilate(tracked, np.ones((3, 3), np.uint8)) - cv2.erode(
        tracked, np.ones((3, 3), np.uint8))).astype(bool)
    b, g, r = (frames[t][edge].astype(int).T)
    orange = (r > 170) & (g > 80) & (g < 160) & (b < 90)
    assert orange.mean() > 0.3, orange.mean()


def test_a_legend_and_the_frame_number_are_in_the_corner(exported) -> None:
    _, source, frames, _, _ = exported
    for t in (0, 11):
        corner = frames[t][6:56, 6:200].astype(float)
        plain = source[t][6:56, 6:200, ::-1].astype(float)
        # a darkened band, with white text and the two swatches on it
        assert corner.mean() < 0.6 * plain.mean(), (corner.mean(), plain.mean())
        assert (corner.min(axis=2) > 200).sum() > 100  # white text
    # the frame number changes with the frame: the corners differ between frames 0 and 11
    assert np.abs(frames[0][6:26, 6:120].astype(int) - frames[11][6:26, 6:120]).max() > 100
