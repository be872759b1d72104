"""Exports for coaches: the overlay video (cylinders drawn over the video) and the markers CSV.

The overlay is H.264 in MP4 (yuv420p, ``+faststart``), which every browser plays. It is written
with PyAV (FFmpeg's libx264): the OpenCV wheel writes only MPEG-4 Part 2 (``mp4v``, which
Chromium refuses: "no supported source") or VP8/VP9 WebM, and its VP9 took 37 s for 150 frames
at 640 x 480 where libx264 ``veryfast`` takes 2.5 s (measured on this 2-core machine).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np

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
    """Where a run's overlay MP4 (H.264) is written (the export job) and served from (the API)."""
    return Path(data_dir) / "exports" / f"{run_id}.overlay.mp4"


def overlay_video(run: RunData, video: VideoFrames, out_path: Path, truth: bool = True,
                  progress: Callable[[int], None] | None = None) -> Path:
    """Write the video with the tracked body (orange outlines) and, when asked and present,
    the truth (green, filled) drawn over every frame as the Coach tab draws them, so neither
    hides the other, with a legend and the frame number in the corner; H.264 MP4 (written to
    a temporary file, then moved)."""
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
    frames = min(run.n_frames, video.n_frames)
    with h264_writer(tmp, out_path, camera.fps, camera.width, camera.height) as write:
        with_truth = truth and run.truth is not None
        for t in range(frames):
            image = video.image(t)[:, :, ::-1]
            bodies = []
            if with_truth:
                bodies.append((run.truth[t], TRUTH_RGB[::-1], 0.5, 1))
            bodies.append((run.arrays["estimate_markers"][t], TRACKED_RGB[::-1], 0.0, 2))
            image = draw_bodies(image, camera, body, bodies)
            write(draw_legend(image, run, t, with_truth))
            if progress is not None:
                progress(t + 1)


def draw_legend(image: np.ndarray, run: RunData, t: int, truth: bool) -> np.ndarray:
    """``image`` (BGR) with a legend in its top-left corner on a dark band: the frame number
    and what each colour is (a video sent to a coach has no page around it to say so)."""
    rows = [(f"frame {t} / {run.n_frames - 1}", None, 0)]
    if truth:
        rows.append(("ground truth (filled)", TRUTH_RGB[::-1], -1))
    rows.append((f"tracked: {run.id} ({run.header.get('method', '?')})", TRACKED_RGB[::-1], 2))
    font, size, line = cv2.FONT_HERSHEY_SIMPLEX, 0.45, 18
    width = max(cv2.getTextSize(text, font, size, 1)[0][0] for text, _, _ in rows) + 34
    height = line * len(rows) + 8
    out = image.copy()
    band = out[4:4 + height, 4:4 + width]
    band[:] = (0.35 * band).astype(band.dtype)
    for i, (text, color, thickness) in enumerate(rows):
        y = 4 + line * (i + 1)
        if color is not None:
            cv2.rectangle(out, (10, y - 11), (22, y + 1), color, thickness)
        cv2.putText(out, text, (28 if color is not None else 10, y), font, size,
                    (255, 255, 255), 1, cv2.LINE_AA)
    return out


@contextmanager
def h264_writer(path: Path, name: Path, fps: float, width: int, height: int,
                crf: int = 20) -> Iterator[Callable[[np.ndarray], None]]:
    """``write(bgr_image)`` appends a frame to an H.264 MP4 at ``path`` (``name`` is the file
    errors mention). yuv420p needs even sizes, so an odd last row or column is dropped."""
    even_w, even_h = width - width % 2, height - height % 2
    try:
        container = av.open(str(path), "w", format="mp4", options={"movflags": "+faststart"})
        stream = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
    except (av.FFmpegError, ValueError) as exc:
        raise BundleError(f"cannot write H.264 MP4 video ({exc})", name) from None
    stream.width, stream.height, stream.pix_fmt = even_w, even_h, "yuv420p"
    stream.options = {"preset": "veryfast", "crf": str(crf)}

    def write(image: np.ndarray) -> None:
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image[:even_h, :even_w]),
                                           format="bgr24")
        container.mux(stream.encode(frame))

    try:
        yield write
        container.mux(stream.encode(None))
    finally:
        container.close()
