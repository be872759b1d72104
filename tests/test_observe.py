"""Observation: background subtraction recovers the rendered silhouette; blurred edge maps."""

from __future__ import annotations

import numpy as np
import pytest
from vision_fixtures import walk_bundle, walk_camera, walk_landmarks

from gpdmgraph.errors import BundleError
from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.observe import Observation, grid_sample
from gpdmgraph.vision.render import body_scale, render_frame


def test_foreground_matches_the_true_silhouette():
    bundle = CaptureBundle.open(walk_bundle())
    landmarks = walk_landmarks()
    scale = body_scale(landmarks)
    flat = np.zeros((480, 640, 3), np.float32)
    ious = []
    for t in range(0, 150, 5):
        obs = bundle.observation(t)
        _, truth = render_frame(landmarks[t], walk_camera(), flat, np.random.default_rng(0),
                                scale=scale)
        ious.append((obs.foreground & truth).sum() / (obs.foreground | truth).sum())
    assert np.mean(ious) >= 0.9
    assert np.min(ious) >= 0.8


def test_edges_are_blurred_and_near_the_body():
    bundle = CaptureBundle.open(walk_bundle())
    obs = bundle.observation(60)
    assert obs.edges.dtype == np.float32 and obs.edges.shape == (480, 640)
    assert obs.edges.min() >= 0.0 and obs.edges.max() == pytest.approx(1.0)
    # blurred: a good share of pixels carry partial edge evidence
    assert ((obs.edges > 0.05) & (obs.edges < 0.6)).sum() > 2 * (obs.edges >= 0.6).sum()
    ys, xs = np.nonzero(obs.edges > 0.2)
    fy, fx = np.nonzero(obs.foreground)
    assert fx.min() - 20 <= xs.min() and xs.max() <= fx.max() + 20
    assert obs.fg_area == obs.foreground.sum() and 100 <= len(obs.fg_points) <= 160


def test_empty_frame_has_no_foreground():
    bundle = CaptureBundle.open(walk_bundle())
    noisy = np.clip(bundle.background.astype(float)
                    + np.random.default_rng(1).normal(0, 3, bundle.background.shape), 0, 255)
    obs = Observation.from_frame(noisy.astype(np.uint8), bundle.background)
    assert obs.foreground.sum() == 0 and len(obs.fg_points) == 0


def test_mismatched_sizes_are_refused():
    with pytest.raises(BundleError, match="same size"):
        Observation.from_frame(np.zeros((480, 640, 3), np.uint8), np.zeros((240, 320, 3), np.uint8))


def test_grid_sample_covers_the_mask():
    mask = np.zeros((100, 100), bool)
    mask[20:60, 30:50] = True
    points = grid_sample(mask, 50)
    assert 30 <= len(points) <= 50
    assert mask[points[:, 1].astype(int), points[:, 0].astype(int)].all()
