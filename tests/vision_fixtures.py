"""Shared data of the vision tests: the CMU 07_05 walk and rendered bundles of it, made once."""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np

from gpdmgraph import datasets
from gpdmgraph.motion import Motion, landmark_indices, load_motion
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.track.capture import render_motion
from gpdmgraph.vision.body import BodyModel
from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.camera import Camera
from gpdmgraph.vision.render import render_capture

_ROOT = Path(tempfile.mkdtemp(prefix="gpdmgraph-vision-tests-"))
atexit.register(shutil.rmtree, _ROOT, True)


@functools.cache
def walk() -> Motion:
    """CMU 07_05 at 60 Hz, frames 1-150 (the walking test protocol)."""
    return load_motion(datasets.path("07_05")).resample(60).select(1, 150)


@functools.cache
def walk_landmarks() -> np.ndarray:
    """(150, 20, 3) mm landmarks of the walk."""
    motion = walk()
    return motion.joint_positions()[:, landmark_indices(motion.skeleton)]


@functools.cache
def walk_camera(azimuth_deg: float = 30.0) -> Camera:
    """The default camera (30 degrees off the side view), or one turned to ``azimuth_deg``."""
    return Camera.default_for(walk().root_positions, azimuth_deg=azimuth_deg)


@functools.cache
def walk_body() -> BodyModel:
    return BodyModel.from_markers(walk_landmarks()[:, :15])


@functools.cache
def walk_bundle(first: int = 1, last: int = 150, seed: int = 0, azimuth_deg: float = 30.0
                ) -> Path:
    """A capture bundle of walk frames first..last (1-based) seen from ``azimuth_deg``,
    rendered once per test run."""
    motion = walk()
    out = _ROOT / f"walk-{first}-{last}-{seed}-{azimuth_deg:g}"
    return render_capture(walk_landmarks()[first - 1:last], walk_camera(azimuth_deg), out,
                          seed=seed, root=motion.root_positions[first - 1:last],
                          frames=motion.frame_numbers[first - 1:last], source=motion.source)


def protocol_start(protocol: str, frames: int, folder: Path, seed: int = 3):
    """(bundle path, motion, spec, observations, camera, truth) of the first ``frames`` test
    frames of a protocol, rendered into ``folder`` with the motion's own feature spec."""
    motion = datasets.protocol(protocol).test_motion().select(1, frames)
    spec = FeatureSpec.fit([motion])
    path = render_motion(motion, folder / "bundle", seed=seed, spec=spec)
    with CaptureBundle.open(path) as bundle:
        observations = [bundle.observation(i) for i in range(frames)]
        camera, truth = bundle.camera, bundle.truth
    return path, motion, spec, observations, camera, truth


def read_video(path: Path) -> tuple[list[np.ndarray], float]:
    """Every frame of a video file as OpenCV reads it (BGR), and its frame rate."""
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(image)
    fps = capture.get(cv2.CAP_PROP_FPS)
    capture.release()
    return frames, fps
