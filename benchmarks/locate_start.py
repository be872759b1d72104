"""Could the filter find its own start in a capture without truth? A prototype, measured.

Run: ``python benchmarks/locate_start.py RESULTS CELL [CELL ...]`` (cells of a
``gpdmgraph experiment tracking`` folder, e.g. ``walking-s0 jogging-s1``). For each cell it
searches the first frame for the training pose, floor position and heading that the filter's
likelihood likes best (the lowest silhouette pixels' ray meets the floor near the feet; a
coarse search of up to 120 training poses x 24 headings x 5 x 5 offsets of 150 mm around that
point, then three fine ones, each with the body fitted where the last one put it), then tracks
the cell's render with the graph from that start and from the true one (filter seed 0).

On the fresh machine of 2026-12-24 (Table 3's cells of that day):

    walking-s0: ground off 8 mm, heading off -0.27 rad, pose Eq. 8 0.038; 39.4 mm (true start 25.4)
    walking-s1: ground off 97 mm, heading off -0.29 rad, pose Eq. 8 0.268; 423.5 mm (26.4)
    walking-s2: ground off 22 mm, heading off -0.36 rad, pose Eq. 8 0.271; 362.6 mm (26.8)
    jogging-s0: ground off 45 mm, heading off +0.31 rad, pose Eq. 8 0.025; 107.2 mm (54.1)
    jogging-s1: ground off 45 mm, heading off +0.38 rad, pose Eq. 8 0.025; 142.0 mm (49.9)
    walking_across_takes-s0: ground off 12 mm, heading off -0.06 rad, pose Eq. 8 0.083; 49.2 (52.0)
    gesture-s0: ground off 369 mm, heading off +0.08 rad, pose Eq. 8 0.110; 232.2 mm (318.2)

One silhouette does not tell a stride from its mirror (walking-s1 and s2 picked poses 0.27 from
the truth's, whose nearest training pose is 0.001-0.04 away) and pins the heading to about 0.3
rad; and the tracker keeps its start's errors: from the true pose with its root moved by +20
or -20 mm in x (mostly along the camera's line of sight) the graph tracks walking-s0 at 28.5 and
33.3 mm, by +20 mm in z at 26.5, by +50 mm in x at 46.2, turned by 0.05 rad at 26.2 (25.4 at the
true root). So the app and ``gpdmgraph track`` ask for the start (``--init-pose``) rather
than guess it; a start found this way would need the filter to carry several hypotheses through
the first frames.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from gpdmgraph.errors import BundleError
from gpdmgraph.motion.distance import pose_distance
from gpdmgraph.motion.features import FeatureSpec, RootStart
from gpdmgraph.vision.body import BodyModel
from gpdmgraph.vision.calibrate import calibrate_body
from gpdmgraph.vision.camera import Camera
from gpdmgraph.vision.likelihood import LikelihoodSettings, log_likelihood
from gpdmgraph.vision.observe import Observation

MIN_PIXELS = 200
"""Fewest foreground pixels taken for a person (fewer: the frame shows nobody)."""
FOOT_SHARE = 0.03
"""The silhouette's lowest share of pixels, whose middle is taken for the feet."""
COARSE_HEADINGS = 24
"""Headings tried on the whole circle (15 degrees apart)."""
COARSE_MM = np.arange(-300.0, 301.0, 150.0)
"""Floor offsets tried around the feet's point, on each axis (the pelvis is within a stride)."""
COARSE_POSES = 120
"""Most training poses tried in the coarse search (evenly spaced over the training frames)."""
FINE_MM = np.arange(-100.0, 101.0, 50.0)
FINE_HEADINGS_RAD = np.deg2rad(np.arange(-10.0, 10.1, 5.0))
FINE_ROUNDS = 3
"""Fine searches, each on a grid half the last one's, each with the body fitted (radius scale
and soles, :func:`calibrate_body`) where the last search put it: with the cones' default girth
a search drifts about 100 mm towards the camera (CMU 07_05's walk), as a too-thin body does."""
CHUNK = 8192
"""Hypotheses scored at once (bounds the memory of one likelihood call)."""


def floor_point(foreground: np.ndarray, camera: Camera) -> np.ndarray:
    """(x, z) mm where the ray through the middle of the silhouette's lowest pixels meets the
    floor. BundleError when the foreground holds no person or that ray never reaches the
    floor (a camera looking up)."""
    import cv2

    rows, cols = np.nonzero(foreground > 0.5)
    if len(rows) < MIN_PIXELS:
        raise BundleError(f"the first frame shows no person against the background "
                          f"({len(rows)} foreground pixels); give the root in --init-pose "
                          "('ground' [x, z] mm and 'heading' rad)")
    low = rows >= np.quantile(rows, 1.0 - FOOT_SHARE)
    pixel = np.array([[[np.median(cols[low]), np.max(rows)]]], dtype=np.float64)
    normal = cv2.undistortPoints(pixel, camera.K, camera.dist).reshape(2)
    direction = camera.R.T @ np.array([normal[0], normal[1], 1.0])
    centre = camera.center
    if direction[1] * centre[1] >= 0.0:
        raise BundleError("the camera does not see the floor below the person; give the root "
                          "in --init-pose ('ground' [x, z] mm and 'heading' rad)")
    point = centre - centre[1] / direction[1] * direction
    return point[[0, 2]]


def locate_start(spec: FeatureSpec, poses: np.ndarray, observation: Observation,
                 camera: Camera, settings: LikelihoodSettings = LikelihoodSettings()
                 ) -> tuple[np.ndarray, RootStart]:
    """The pose among ``poses`` (N, D), e.g. the model's training poses, and the floor position
    and heading that best explain the first frame. Coarse: up to 120 of the poses x 24 headings
    x 5 x 5 offsets of 150 mm around the feet's floor point; then three times every pose x 5
    headings x 5 x 5 offsets around the last best (10, 5, 2.5 degrees apart; 50, 25, 12.5 mm),
    with the body fitted there."""
    poses = np.asarray(poses, dtype=float).reshape(len(poses), -1)
    centre = floor_point(observation.foreground, camera)
    body = BodyModel.from_markers(spec.markers(poses[:1], centre[None], np.zeros(1))[0])
    step = max(1, int(np.ceil(len(poses) / COARSE_POSES)))
    headings = np.arange(COARSE_HEADINGS) * (2.0 * np.pi / COARSE_HEADINGS)
    pick, ground, heading = _best(spec, poses, np.arange(0, len(poses), step),
                                  _grid(centre, COARSE_MM), headings, observation, camera, body,
                                  settings)
    for shrink in 0.5 ** np.arange(FINE_ROUNDS):
        marks = spec.markers(poses[pick][None], ground[None], np.array([heading]))[0]
        body = calibrate_body(BodyModel.from_markers(marks), marks, observation, camera,
                              settings)
        pick, ground, heading = _best(spec, poses, np.arange(len(poses)),
                                      _grid(ground, shrink * FINE_MM),
                                      heading + shrink * FINE_HEADINGS_RAD, observation, camera,
                                      body, settings)
    return poses[pick], RootStart(x=float(ground[0]), z=float(ground[1]),
                                  heading=float(np.angle(np.exp(1j * heading))))


def _grid(around: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(len(offsets)^2, 2) floor points on a square grid of offsets around ``around``."""
    dx, dz = np.meshgrid(offsets, offsets, indexing="ij")
    return around + np.stack([dx.ravel(), dz.ravel()], axis=1)


def _best(spec: FeatureSpec, poses: np.ndarray, which: np.ndarray, grounds: np.ndarray,
          headings: np.ndarray, observation: Observation, camera: Camera, body: BodyModel,
          settings: LikelihoodSettings) -> tuple[int, np.ndarray, float]:
    """The (pose index, ground, heading) of the most likely of ``which`` x ``grounds`` x
    ``headings``, scored in chunks."""
    n_g, n_h = len(grounds), len(headings)
    total = len(which) * n_g * n_h
    best_ll, best_i = -np.inf, 0
    for start in range(0, total, CHUNK):
        i = np.arange(start, min(start + CHUNK, total))
        pose_i, rest = np.divmod(i, n_g * n_h)
        ground_i, heading_i = np.divmod(rest, n_h)
        markers = spec.markers(poses[which[pose_i]], grounds[ground_i], headings[heading_i])
        ll = log_likelihood(markers, observation, camera, body, settings)
        j = int(np.argmax(ll))
        if ll[j] > best_ll:
            best_ll, best_i = float(ll[j]), int(i[j])
    pose_i, rest = divmod(best_i, n_g * n_h)
    ground_i, heading_i = divmod(rest, n_h)
    return int(which[pose_i]), grounds[ground_i], float(headings[heading_i])



def main(argv: list[str]) -> None:
    from gpdmgraph.graph.io import load_model
    from gpdmgraph.track.filter import fit_root, true_poses
    from gpdmgraph.track.session import InitialPose, track_bundle
    from gpdmgraph.track.settings import FilterSettings
    from gpdmgraph.vision.bundle import CaptureBundle

    if len(argv) < 2:
        raise SystemExit(__doc__)
    cells = f"{argv[0]}/cells"
    for cell in argv[1:]:
        protocol, seed = cell.rsplit("-s", 1)
        bundle = f"{cells}/{cell}-bundle"
        model_path = f"{cells}/{protocol}-graph-s{seed}.gpdmgraph.npz"
        model = load_model(model_path)
        with CaptureBundle.open(bundle) as capture:
            observation = capture.observation(0)
            pose = true_poses(capture.truth, model.spec)[0]
            truth = fit_root(model.spec.markers(pose[None], np.zeros((1, 2)), np.zeros(1))[0],
                             capture.truth.markers[0])
            start = time.perf_counter()
            found, root = locate_start(model.spec, model.training_poses(), observation,
                                       capture.camera)
            seconds = time.perf_counter() - start
        from_truth = track_bundle(bundle, model_path, "graph", FilterSettings(), 0)
        from_found = track_bundle(bundle, model_path, "graph", FilterSettings(), 0, None,
                                  InitialPose(found, root))
        print(f"{cell}: located in {seconds:.1f} s, ground off "
              f"{np.hypot(root.x - truth.x, root.z - truth.z):.0f} mm, heading off "
              f"{np.angle(np.exp(1j * (root.heading - truth.heading))):+.2f} rad, pose Eq. 8 "
              f"{pose_distance(model.spec, found[None], pose[None])[0, 0]:.3f}; tracked "
              f"{from_found['error_mm'].mean():.1f} mm against "
              f"{from_truth['error_mm'].mean():.1f} from the true start", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
