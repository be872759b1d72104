"""An uploaded ``.avi`` or ``.mov`` video converted to the ``.mp4`` a capture bundle reads.

A capture bundle's video is ``video.mp4`` (read with OpenCV, frames taken by index), so an upload
of another container is re-encoded: every frame is read with OpenCV and written as mp4v into a
temporary file beside the target, which is then checked (as many frames as were read, the same
frame rate) and put in place in one step (:func:`gpdmgraph.atomic.atomic_path`). A file OpenCV
cannot read, one that ends before the frame count it declares, or one whose frames change size
is refused with a message that says how to convert it by hand instead.

The upload route only receives the file and :func:`probe` s it (its first frame and frame rate,
milliseconds); the conversion itself runs as a background job (``convert`` in
:mod:`app.job_kinds`), reporting frames converted over frames declared, and stops at its next
frame once cancelled (a ``progress`` callback that raises), leaving no file behind.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import cv2

from gpdmgraph.atomic import atomic_path
from gpdmgraph.errors import InputError

CONVERTED = (".avi", ".mov")
"""Video suffixes an upload converts to .mp4."""
MAX_FRAMES = 100_000
"""Most frames converted (about 28 minutes at 60 fps): a bound on the time a job takes."""
BY_HAND = "convert it yourself, e.g. ffmpeg -i {name} -c:v mpeg4 -q:v 2 {out}"
PROGRESS_EVERY = 10
"""Frames between two progress reports (and two looks at a cancel)."""

Progress = Callable[[int, int, str], None]
"""``progress(done, total, stage)``: ``done`` of ``total`` frames (``total`` 0 when the file
does not declare its frame count) in ``stage`` ("converting" or "checking"); it may raise to
stop the conversion (a cancelled job), which then leaves nothing behind."""


class ConvertError(InputError):
    """A video that cannot be converted (the message names the file and says why)."""

    def __init__(self, name: str, why: str):
        stem, mp4 = Path(name).stem, Path(name).suffix.lower() == ".mp4"
        out = f"{stem}-mpeg4.mp4" if mp4 else f"{stem}.mp4"  # never the file it reads
        super().__init__(f"{name}: {why}; " + BY_HAND.format(name=name, out=out))


def _frame_count(path: Path, total: int, progress: Progress | None) -> tuple[int, float]:
    capture = cv2.VideoCapture(str(path))
    try:
        count = 0
        while capture.grab():
            count += 1
            if progress is not None and count % PROGRESS_EVERY == 0:
                progress(count, total, "checking")
        return count, float(capture.get(cv2.CAP_PROP_FPS))
    finally:
        capture.release()


def _opened(source: Path, name: str) -> tuple[cv2.VideoCapture, dict, object]:
    """The capture of ``source``, what it says of itself and its first frame (ConvertError
    when OpenCV cannot read it, reads no frame, or the frame rate is unknown)."""
    capture = cv2.VideoCapture(str(source))
    try:
        if not capture.isOpened():
            raise ConvertError(name, "OpenCV cannot read it as a video")
        fps = float(capture.get(cv2.CAP_PROP_FPS))
        declared = max(int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0), 0)
        ok, frame = capture.read()
        if not ok:
            raise ConvertError(name, "OpenCV reads no frame from it")
        if not (math.isfinite(fps) and 0 < fps <= 1000):
            raise ConvertError(name, f"its frame rate ({fps:g} fps) is unknown")
    except BaseException:
        capture.release()
        raise
    height, width = frame.shape[:2]
    return capture, {"frames": declared, "fps": fps, "width": width, "height": height}, frame


def probe(source: Path, name: str) -> dict:
    """What a video says of itself: ``frames`` (declared; 0 when it does not say), ``fps``,
    ``width`` and ``height``, read from its header and first frame only (fast). ConvertError
    when OpenCV cannot read it, reads no frame or does not know its frame rate."""
    capture, info, _ = _opened(source, name)
    capture.release()
    return info


def convert_to_mp4(source: Path, target: Path, name: str, replace: bool = False,
                   max_bytes: int | None = None, max_frames: int = MAX_FRAMES,
                   progress: Progress | None = None) -> dict:
    """Re-encode the video at ``source`` (uploaded as ``name``) to mp4v at ``target``.

    Returns ``frames``, ``fps``, ``width`` and ``height``. ConvertError when OpenCV cannot read
    it, it has no frames or no frame rate, it ends before its declared frame count, its frames
    change size, or it has more than ``max_frames`` frames or its .mp4 more than ``max_bytes``;
    FileExistsError when ``target`` appeared meanwhile and not ``replace``. ``progress`` is
    told every :data:`PROGRESS_EVERY` frames; whatever it raises stops the conversion. Nothing
    is left at ``target`` unless it succeeded."""
    capture, info, frame = _opened(source, name)
    fps, declared, width, height = info["fps"], info["frames"], info["width"], info["height"]
    try:
        with atomic_path(target, replace=replace) as tmp:
            writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps,
                                     (width, height))
            if not writer.isOpened():
                raise ConvertError(name, "OpenCV cannot write mp4v video here")
            frames, ok = 0, True
            try:
                while ok:
                    if frame.shape[:2] != (height, width):
                        raise ConvertError(name, f"frame {frames + 1} is {frame.shape[1]} x "
                                                 f"{frame.shape[0]}, the first {width} x "
                                                 f"{height}")
                    frames += 1
                    if frames > max_frames:
                        raise ConvertError(name, f"it has more than {max_frames} frames")
                    writer.write(frame)
                    if progress is not None and frames % PROGRESS_EVERY == 0:
                        progress(frames, declared, "converting")
                    ok, frame = capture.read()
            finally:
                writer.release()
            if declared > frames:
                raise ConvertError(name, f"it says {declared} frames and OpenCV reads "
                                         f"{frames} (cut short?)")
            size = tmp.stat().st_size
            if max_bytes is not None and size > max_bytes:
                raise ConvertError(name, f"as .mp4 it is {size} bytes, over the upload limit "
                                         f"of {max_bytes} bytes")
            written, written_fps = _frame_count(tmp, frames, progress)
            if written != frames or not math.isclose(written_fps, fps, rel_tol=1e-3):
                raise ConvertError(name, f"the .mp4 came out with {written} frames at "
                                         f"{written_fps:g} fps, not {frames} at {fps:g}")
    finally:
        capture.release()
    return {"frames": frames, "fps": fps, "width": width, "height": height}
