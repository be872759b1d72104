"""Exports for coaches: the overlay video (cylinders drawn over the video) and the markers CSV."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from pathlib import Path

import cv2

from app.colors import TRACKED_RGB, TRUTH_RGB
from app.geometry import draw_bodies
from app.runs import RunData, VideoFrames
from gpdmgraph.atomic import atomic_path
from gpdmgraph.errors import BundleError
from gpdmgraph.motion.skeleton import MARKER_NAMES
from gpdmgraph.vision.body import BodyModel


def markers_csv(run: RunData) -> str:
    """One row per frame: frame (0-based), source frame, error (mm), then x, y, z (mm) of each
    of the 15 tracked markers (and the truth's, when the run has it)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    header = ["frame", "frame_number", "error_mm"]
    header += [f"{name}_{axis}" for name in MARKER_NAMES for axis in "xyz"]
    if run.truth is not None:
        header += [f"truth_{name}_{axis}" for name in MARKER_NAMES for axis in "xyz"]
    writer.writerow(header)
    est = run.arrays["estimate_markers"].reshape(run.n_frames, -1)
    truth = None if run.truth is None else run.truth.reshape(run.n_frames, -1)
    for t in range(run.n_frames):
        row = [t, int(run.arrays["frame_numbers"][t]),
               "" if run.error_mm is None else f"{run.error_mm[t]:.2f}"]
        row += [f"{v:.2f}" for v in est[t]]
        if truth is not None:
            row += [f"{v:.2f}" for v in truth[t]]
        writer.writerow(row)
    return buffer.getvalue()


def overlay_path(data_dir: Path, run_id: str) -> Path:
    """Where a run's overlay MP4 is written (the export job) and served from (the API)."""
    return Path(data_dir) / "exports" / f"{run_id}.overlay.mp4"


def overlay_video(run: RunData, video: VideoFrames, out_path: Path, truth: bool = True,
                  progress: Callable[[int], None] | None = None) -> Path:
    """Write the video with the tracked body (orange) and, when asked and present, the truth
    (green) drawn over every frame, as MP4 (written to a temporary file, then moved)."""
    reference = run.truth if run.truth is not None else run.arrays["estimate_markers"]
    body = BodyModel.from_markers(reference)
    out_path = Path(out_path)
    with atomic_path(out_path) as tmp:
        _write_overlay(tmp, out_path, video, run, body, truth, progress)
    return out_path


def _write_overlay(tmp: Path, out_path: Path, video: VideoFrames, run: RunData, body: BodyModel,
                   truth: bool, progress: Callable[[int], None] | None) -> None:
    """Draw every frame into the MP4 at ``tmp`` (``out_path`` names it in errors)."""
    camera = video.bundle.camera
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), camera.fps,
                             (camera.width, camera.height))
    try:
        if not writer.isOpened():
            raise BundleError("OpenCV cannot write MP4 video", out_path)
        frames = min(run.n_frames, video.n_frames)
        for t in range(frames):
            image = video.image(t)[:, :, ::-1]
            bodies = []
            if truth and run.truth is not None:
                bodies.append((run.truth[t], TRUTH_RGB[::-1], 0.35))
            bodies.append((run.arrays["estimate_markers"][t], TRACKED_RGB[::-1], 0.45))
            writer.write(draw_bodies(image, camera, body, bodies))
            if progress is not None:
                progress(t + 1)
    finally:
        writer.release()
