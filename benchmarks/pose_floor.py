"""How close can a model's decoded poses come to the test motion at all (a tracking floor)?

Trains the protocol's GPDM graph (seed 0) and decodes a dense set of latent points of every space:
each training point, and 20 points around each (Gaussian, 5 % of the space's latent spread). For
every test frame it picks the decoded pose whose 15 markers (relative to the pelvis) are nearest
the true ones: an oracle that no filter can beat with these poses. It prints the oracle's mean
pose error (mm), and the forward speed and floor level (lowest ankle) of those poses against the
test motion's; and how far (Eq. 8) each test pose is from the nearest training pose.

    python benchmarks/pose_floor.py [walking|jogging|gesture]
"""

from __future__ import annotations

import sys

import numpy as np

from gpdmgraph import datasets
from gpdmgraph.graph import learn_model
from gpdmgraph.graph.segment import SegmentSettings
from gpdmgraph.motion.distance import joint_weights, quat_distance
from gpdmgraph.vision.body import ANKLES

AROUND = 20
"""Latent points drawn around each training point."""
SPREAD = 0.05
"""Their standard deviation, as a share of the space's latent spread."""


def main() -> None:
    name = sys.argv[1] if len(sys.argv) > 1 else "walking"
    protocol = datasets.protocol(name)
    model = learn_model(protocol.training_motions(), "graph", SegmentSettings(seed=0))
    spec = model.spec
    rng = np.random.default_rng(0)
    space = np.concatenate([np.full(len(g.Z_), k) for k, g in enumerate(model.gpdms)])
    latent = np.vstack([g.Z_ for g in model.gpdms])
    spread = np.array([np.std(g.Z_) for g in model.gpdms])[space]
    space = np.concatenate([space, np.repeat(space, AROUND)])
    latent = np.vstack([latent, np.repeat(latent, AROUND, axis=0)
                        + rng.normal(0.0, SPREAD, (len(latent) * AROUND, latent.shape[1]))
                        * np.repeat(spread, AROUND)[:, None]])
    decoded = model.decode(space, latent)
    test = spec.encode(protocol.test_motion())

    def at_origin(poses: np.ndarray) -> np.ndarray:
        return spec.markers(poses, np.zeros((len(poses), 2)), np.zeros(len(poses)))

    def lowest_ankle(markers: np.ndarray) -> float:
        return float(np.median(markers[:, ANKLES, 1].min(axis=1)))

    decoded_markers, test_markers = at_origin(decoded), at_origin(test)
    candidates = decoded_markers - decoded_markers[:, :1]
    truth = test_markers - test_markers[:, :1]
    errors = np.array([np.linalg.norm(candidates - t, axis=-1).mean(axis=-1) for t in truth])
    best = errors.argmin(axis=1)
    print(f"{name}: {len(decoded)} decoded poses of {model.n_spaces} spaces, "
          f"{len(test)} test frames")
    print(f"  oracle pose error (markers relative to the pelvis): "
          f"{errors.min(axis=1).mean():.1f} mm")
    print(f"  forward speed: decoded by the oracle's poses {decoded[best, -3].mean():.0f} mm/s, "
          f"test motion {test[:, -3].mean():.0f} mm/s")
    nearest = quat_distance(spec.joint_quaternions(test),
                            spec.joint_quaternions(model.training_poses()),
                            joint_weights(spec)).min(axis=1)
    print(f"  Eq. 8 distance of each test pose to the nearest training pose: median "
          f"{np.median(nearest):.3f}, largest {nearest.max():.3f}")
    print(f"  lowest ankle above the floor (median over the frames): the oracle's poses "
          f"{lowest_ankle(decoded_markers[best]):.0f} mm, "
          f"test motion {lowest_ankle(test_markers):.0f} mm")


if __name__ == "__main__":
    main()
