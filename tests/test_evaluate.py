"""15-marker tracking error in mm."""

from __future__ import annotations

import numpy as np
import pytest

from gpdmgraph.errors import RunFileError
from gpdmgraph.track.evaluate import evaluate_run, marker_errors
from gpdmgraph.track.run import TrackingRun


def make_run(frames: int, truth: bool = True) -> TrackingRun:
    """A run whose estimate is 10 mm off the truth on every axis (sqrt(300) mm per marker)."""
    rng = np.random.default_rng(0)
    estimate = rng.normal(900, 300, (frames, 15, 3)).astype(np.float32)
    arrays = {"estimate_markers": estimate}
    if truth:
        arrays["truth_markers"] = estimate + 10.0
    return TrackingRun({"frames": frames, "method": "graph"}, arrays)


def test_marker_error_is_the_mean_distance_over_the_15_markers():
    truth = np.zeros((2, 15, 3))
    estimate = truth.copy()
    estimate[0, :, 0] = 30.0          # every marker 30 mm off
    estimate[1, 0] = (0.0, 40.0, 30.0)  # one marker 50 mm off
    np.testing.assert_allclose(marker_errors(estimate, truth), [30.0, 50.0 / 15])


def test_shapes_are_checked():
    with pytest.raises(ValueError, match="15, 3"):
        marker_errors(np.zeros((3, 14, 3)), np.zeros((3, 14, 3)))


def test_evaluate_run_reports_mean_median_and_per_frame():
    result = evaluate_run(make_run(8))
    assert set(result) == {"mean_error_mm", "median_error_mm", "frames", "per_frame_mm",
                           "root_error_mm", "pose_error_mm"}
    assert result["frames"] == 8 and len(result["per_frame_mm"]) == 8
    assert result["mean_error_mm"] == pytest.approx(np.sqrt(300.0), rel=1e-5)


def test_a_run_without_truth_cannot_be_evaluated():
    with pytest.raises(RunFileError, match="no truth"):
        evaluate_run(make_run(3, truth=False), "r.run.npz")


def test_error_split_separates_place_from_shape():
    from gpdmgraph.track.evaluate import error_split

    rng = np.random.default_rng(3)
    truth = rng.normal(0.0, 300.0, (20, 15, 3))
    shifted = truth + np.array([30.0, 0.0, 40.0])          # same shape, 50 mm off on the ground
    assert error_split(shifted, truth) == pytest.approx((50.0, 0.0), abs=1e-9)
    bent = truth.copy()
    bent[:, 1:] += np.array([0.0, 10.0, 0.0])              # same place, markers 10 mm up
    assert error_split(bent, truth) == pytest.approx((0.0, 140 / 15), abs=1e-5)
