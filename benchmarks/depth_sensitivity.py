"""How much the likelihood sees of a body moved along the camera's depth axis versus sideways.

Renders the walking test capture (CMU 07_05 frames 1-150 at 60 Hz), calibrates the body on its
first frame, and for every 15th frame scores the true pose moved 100 mm along the camera's depth
axis (on the ground) and 50 mm sideways: the drop in log-likelihood of the outline terms alone
(edge + silhouette) and of the full likelihood (with the ground-contact term).

    python benchmarks/depth_sensitivity.py
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from gpdmgraph import datasets
from gpdmgraph.track.capture import render_motion
from gpdmgraph.vision.body import BodyModel
from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.calibrate import calibrate_body
from gpdmgraph.vision.likelihood import LikelihoodSettings, log_likelihood


def main() -> None:
    motion = datasets.protocol("walking").test_motion()
    with tempfile.TemporaryDirectory() as tmp:
        bundle = CaptureBundle.open(render_motion(motion, Path(tmp) / "walk", seed=0))
        camera, truth = bundle.camera, bundle.truth.markers
        body = calibrate_body(BodyModel.from_markers(truth[:1]), truth[0], bundle.observation(0),
                              camera)
        forward = camera.R[2]
        depth = np.array([forward[0], 0.0, forward[2]]) / np.hypot(forward[0], forward[2])
        side = np.array([-depth[2], 0.0, depth[0]])
        full = LikelihoodSettings()
        outline = replace(full, ground_weight=0.0)
        drops = {("outline", "depth"): [], ("outline", "side"): [], ("full", "depth"): [],
                 ("full", "side"): []}
        for t in range(0, len(truth), 15):
            obs = bundle.observation(t)
            poses = truth[t][None] + np.array([[0, 0, 0], 100 * depth, -100 * depth, 50 * side,
                                               -50 * side])[:, None, :]
            for name, settings in (("outline", outline), ("full", full)):
                ll = log_likelihood(poses, obs, camera, body, settings)
                drops[(name, "depth")].append(ll[0] - ll[1:3].mean())
                drops[(name, "side")].append(ll[0] - ll[3:5].mean())
    for (name, axis), values in drops.items():
        move = "100 mm in depth" if axis == "depth" else "50 mm sideways"
        print(f"{name:8s} likelihood, true pose moved {move:16s}: log-likelihood drops "
              f"{np.mean(values):5.1f} (median {np.median(values):5.1f}) over "
              f"{len(values)} frames")


if __name__ == "__main__":
    main()
