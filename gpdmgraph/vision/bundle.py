"""Reading and validating a capture bundle (ARCHITECTURE section 3).

A bundle is a folder with ``video.mp4``, ``background.png``, ``camera.json`` and, for rendered
captures, ``truth.npz`` and ``meta.json``. Opening one checks everything the tracker relies on
(files present and readable, video and background the camera's size) and names the file at
fault in a :class:`BundleError` or :class:`CameraError`.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from gpdmgraph.errors import BundleError
from gpdmgraph.validate import load_json, npz_kind
from gpdmgraph.vision.camera import Camera
from gpdmgraph.vision.observe import Observation, ObserveSettings

VIDEO, BACKGROUND, CAMERA, TRUTH, META = (
    "video.mp4", "background.png", "camera.json", "truth.npz", "meta.json")


@dataclass(frozen=True)
class Truth:
    """Ground truth of a rendered capture: markers (T, 15, 3) mm, root (T, 3) mm, 1-based
    source frame numbers (T,), and any further arrays (e.g. ``poses``) by name."""

    markers: np.ndarray
    root: np.ndarray
    frames: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)


class CaptureBundle:
    """An opened capture bundle: frames by index, the background, the camera, optional truth."""

    def __init__(self, path: Path, camera: Camera, background: np.ndarray, n_frames: int,
                 truth: Truth | None, meta: dict):
        self.path = path
        self.camera = camera
        self.background = background
        self.n_frames = n_frames
        self.truth = truth
        self.meta = meta
        self._capture: cv2.VideoCapture | None = None
        self._next = 0

    def __len__(self) -> int:
        return self.n_frames

    @classmethod
    def open(cls, path: str | Path) -> CaptureBundle:
        """Open and validate the bundle folder ``path``."""
        path = Path(path)
        if not path.is_dir():
            raise BundleError("capture bundle folder does not exist", path)
        for name in (VIDEO, BACKGROUND, CAMERA):
            if not (path / name).is_file():
                raise BundleError(f"capture bundle has no {name}", path / name)
        camera = Camera.load(path / CAMERA)
        background = cv2.imread(str(path / BACKGROUND), cv2.IMREAD_COLOR)
        if background is None:
            raise BundleError("cannot read the background image", path / BACKGROUND)
        _check_size(background.shape, camera, path / BACKGROUND)
        capture = cv2.VideoCapture(str(path / VIDEO))
        try:
            ok, first = capture.read() if capture.isOpened() else (False, None)
            if not ok:
                raise BundleError("video does not open (not a video OpenCV can read)",
                                  path / VIDEO)
            _check_size(first.shape, camera, path / VIDEO)
            n_frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        finally:
            capture.release()
        if n_frames <= 0:
            raise BundleError("video has no frames", path / VIDEO)
        truth = _load_truth(path / TRUTH, n_frames) if (path / TRUTH).is_file() else None
        meta = _load_meta(path / META) if (path / META).is_file() else {}
        return cls(path, camera, background, n_frames, truth, meta)

    def frame(self, index: int) -> np.ndarray:
        """Frame ``index`` (0-based) as a BGR uint8 image; sequential reads do not seek."""
        if not 0 <= index < self.n_frames:
            raise BundleError(f"frame {index} is outside 0..{self.n_frames - 1}",
                              self.path / VIDEO)
        if self._capture is None:
            self._capture = cv2.VideoCapture(str(self.path / VIDEO))
            self._next = 0
        if index != self._next:
            self._capture.set(cv2.CAP_PROP_POS_FRAMES, index)
        ok, image = self._capture.read()
        if not ok:
            raise BundleError(f"cannot decode frame {index}", self.path / VIDEO)
        self._next = index + 1
        return image

    def observation(self, index: int, settings: ObserveSettings | None = None) -> Observation:
        """Foreground and edge maps of frame ``index``."""
        return Observation.from_frame(self.frame(index), self.background,
                                      settings or ObserveSettings())

    def close(self) -> None:
        """Release the video decoder."""
        if self._capture is not None:
            self._capture.release()
            self._capture = None

    def __enter__(self) -> CaptureBundle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _check_size(shape: tuple, camera: Camera, path: Path) -> None:
    height, width = shape[:2]
    if (width, height) != (camera.width, camera.height):
        raise BundleError(f"image size {width} x {height} differs from the camera's "
                          f"{camera.width} x {camera.height}", path)


NOT_TRUTH = {"empty": "truth is empty, not an npz archive",
             "pickle": "truth holds pickled objects, which are never loaded",
             "other": "truth is not an npz archive"}
"""What a user is told of a truth.npz that is no npz archive, by :func:`npz_kind` (numpy's
own words were of "pickled data" and how to load it unsafely)."""


def _load_truth(path: Path, n_frames: int) -> Truth:
    try:
        if (why := NOT_TRUTH.get(npz_kind(path))) is not None:
            raise BundleError(why, path)
        with np.load(path, allow_pickle=False) as data:  # a zip: an NpzFile
            arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        if isinstance(exc, BundleError):
            raise
        raise BundleError(f"cannot read truth: truncated or corrupt ({exc})", path) from None
    for key, shape in (("markers", (n_frames, 15, 3)), ("root", (n_frames, 3)),
                       ("frames", (n_frames,))):
        if key not in arrays:
            raise BundleError(f"truth has no {key!r} array", path)
        if arrays[key].dtype.kind not in "iuf":
            raise BundleError(f"truth {key!r} must hold numbers, holds {arrays[key].dtype}",
                              path)
        if arrays[key].shape != shape:
            raise BundleError(f"truth {key!r} has shape {arrays[key].shape}, expected {shape} "
                              f"for a {n_frames}-frame video", path)
    markers, root, frames = (arrays.pop(k) for k in ("markers", "root", "frames"))
    if not (np.all(np.isfinite(markers)) and np.all(np.isfinite(root))):
        raise BundleError("truth has non-finite values", path)
    return Truth(markers.astype(np.float64), root.astype(np.float64), frames.astype(np.int64),
                 arrays)


def _load_meta(path: Path) -> dict:
    meta = load_json(path, error=BundleError, max_bytes=1 << 20)
    if not isinstance(meta, dict):
        raise BundleError("meta must be a JSON object", path)
    return meta
