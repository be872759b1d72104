"""Tracking error: the mean Euclidean distance over HumanEva's 15 markers, in mm (Sigal et al.).

The error of a frame is the mean over the 15 markers of the distance between the estimate and the
truth; the error of a run is the mean over its frames (ARCHITECTURE section 3).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from gpdmgraph.errors import RunFileError

if TYPE_CHECKING:  # run.py imports this module: the run type is only named here
    from gpdmgraph.track.run import TrackingRun


def marker_errors(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-frame error (T,) float32 mm of markers (T, 15, 3) against true markers (T, 15, 3)."""
    estimate = np.asarray(estimate, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    if estimate.shape != truth.shape or estimate.shape[-2:] != (15, 3):
        raise ValueError(f"markers {estimate.shape} and truth {truth.shape} must both be "
                         "(T, 15, 3)")
    return np.linalg.norm(estimate - truth, axis=-1).mean(axis=-1).astype(np.float32)


def error_split(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Mean root error (pelvis distance on the ground) and mean pose error (markers relative to
    the pelvis), mm: where a run's error comes from, the body's place or its shape."""
    estimate = np.asarray(estimate, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    root = np.linalg.norm((estimate[:, 0] - truth[:, 0])[:, [0, 2]], axis=-1)
    pose = marker_errors(estimate - estimate[:, :1], truth - truth[:, :1])
    return float(root.mean()), float(pose.mean())


def evaluate_run(run: TrackingRun, path: str = "") -> dict[str, Any]:
    """``mean_error_mm``, ``median_error_mm``, ``frames``, ``per_frame_mm`` of a run, and the
    split into ``root_error_mm`` and ``pose_error_mm`` (see :func:`error_split`)."""
    if "truth_markers" not in run.arrays:
        raise RunFileError("run has no truth to evaluate against (the capture had no "
                           "truth.npz)", path or None)
    per_frame = marker_errors(run["estimate_markers"], run["truth_markers"])
    root, pose = error_split(run["estimate_markers"], run["truth_markers"])
    return {"mean_error_mm": float(per_frame.mean()),
            "median_error_mm": float(np.median(per_frame)),
            "root_error_mm": round(root, 2),
            "pose_error_mm": round(pose, 2),
            "frames": int(len(per_frame)),
            "per_frame_mm": [round(float(e), 3) for e in per_frame]}
