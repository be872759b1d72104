"""Body calibration on the first frame, and the ground-contact (depth) term."""

from __future__ import annotations

import numpy as np
from vision_fixtures import walk_body, walk_bundle

from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.calibrate import calibrate_body
from gpdmgraph.vision.likelihood import likelihood_terms, log_likelihood
from gpdmgraph.vision.observe import floor_distance


def _depth_axis(camera) -> np.ndarray:
    forward = camera.R[2]
    axis = np.array([forward[0], 0.0, forward[2]])
    return axis / np.linalg.norm(axis)


def test_calibration_fits_the_rendered_body_whatever_the_start():
    bundle = CaptureBundle.open(walk_bundle())
    truth, obs = bundle.truth.markers[0], bundle.observation(0)
    body = walk_body()
    fitted = calibrate_body(body, truth, obs, bundle.camera)
    scale = fitted.radii[0, 0] / body.radii[0, 0]
    assert 1.1 <= scale <= 1.6          # the rendered, clothed body is wider than the defaults
    assert 20.0 <= fitted.sole_mm <= 100.0
    fat = calibrate_body(body.scaled(1.5, 0.0), truth, obs, bundle.camera)
    assert np.allclose(fat.radii, fitted.radii, rtol=0.06)
    assert abs(fat.sole_mm - fitted.sole_mm) <= 10.0


def test_calibrated_body_puts_the_best_depth_at_the_truth():
    bundle = CaptureBundle.open(walk_bundle())
    camera = bundle.camera
    body = calibrate_body(walk_body(), bundle.truth.markers[0], bundle.observation(0), camera)
    offsets = np.arange(-300.0, 301.0, 25.0)
    depth = _depth_axis(camera)
    best = []
    for t in range(0, 150, 15):
        poses = bundle.truth.markers[t][None] + offsets[:, None, None] * depth
        best.append(offsets[np.argmax(log_likelihood(poses, bundle.observation(t), camera,
                                                     body))])
    assert np.median(np.abs(best)) <= 50.0


def test_ground_term_sees_depth_that_the_outline_hardly_does():
    bundle = CaptureBundle.open(walk_bundle())
    camera = bundle.camera
    body = calibrate_body(walk_body(), bundle.truth.markers[0], bundle.observation(0), camera)
    t = 40
    obs = bundle.observation(t)
    poses = bundle.truth.markers[t][None] + np.array([0.0, -200.0])[:, None, None] * \
        _depth_axis(camera)
    terms = likelihood_terms(poses, obs, camera, body)
    assert terms["ground"][1] - terms["ground"][0] > 0.15   # about 5 px of a 20 px cap
    outline = terms["outside"] + terms["uncovered"]
    assert outline[1] - outline[0] < terms["ground"][1] - terms["ground"][0]


def test_floor_distance_is_zero_under_the_feet_and_grows_away():
    mask = np.zeros((60, 80), bool)
    mask[10:50, 20:30] = True     # a leg standing on row 49
    mask[10:30, 40:50] = True     # an arm hanging far above the floor line
    dist = floor_distance(mask, band_px=10)[1:-1, 1:-1]
    assert dist[49, 20:30].max() == 0.0
    assert dist[29, 45] > 15.0            # the arm's bottom is not floor contact
    assert 4.0 < dist[54, 25] < 6.0       # five rows below the sole
