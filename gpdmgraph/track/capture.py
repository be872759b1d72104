"""Render a motion into a capture bundle whose truth holds pose vectors in a given layout.

The tracking experiment and the demo render each protocol's test motion after training, with
the trained model's feature spec, so the first frame's true pose seeds the filter directly.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from gpdmgraph.motion import Motion, landmark_indices
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.vision.camera import Camera
from gpdmgraph.vision.render import render_capture


def render_motion(motion: Motion, out: str | Path, seed: int, spec: FeatureSpec | None = None,
                  progress: Callable[[int], None] | None = None,
                  azimuth_deg: float | None = None) -> Path:
    """A bundle of ``motion`` seen by the default HumanEva-like camera (turned to
    ``azimuth_deg`` when given, see :meth:`Camera.default_for`); truth poses use ``spec``
    (default: a spec fitted to the motion itself)."""
    spec = FeatureSpec.fit([motion]) if spec is None else spec
    landmarks = motion.joint_positions()[:, landmark_indices(motion.skeleton)]
    view = {} if azimuth_deg is None else {"azimuth_deg": float(azimuth_deg)}
    camera = Camera.default_for(motion.root_positions, fps=motion.fps, **view)
    return render_capture(landmarks, camera, out, seed=seed, root=motion.root_positions,
                          frames=motion.frame_numbers, source=motion.source,
                          extra_truth={"poses": spec.encode(motion), **spec.to_arrays()},
                          progress=progress)
