"""Could the filter find its own start in a capture without truth? A prototype, measured.

Run: ``python benchmarks/locate_start.py RESULTS CELL [CELL ...] [--starts K] [--early F]``
(cells of a ``gpdmgraph experiment tracking`` folder, e.g. ``walking-s0 jogging-s1``). For each
cell it searches the first frame for the training pose, floor position and heading that the
filter's likelihood likes best (the lowest silhouette pixels' ray meets the floor near the feet;
a coarse search of up to 120 training poses x 24 headings x 5 x 5 offsets of 150 mm around that
point, then three fine ones, each with the body fitted where the last one put it), then tracks
the cell's render with the graph from that start and from the true one (filter seed 0). With
``--starts K`` it refines the K best coarse hypotheses that differ (10 training frames or 30
degrees apart), tracks from each, and prints each one's "early fit": the mean log-likelihood of
its estimate over the first F frames, which a tracker without truth could rank starts by.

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
than guess it.

Several starts, ranked by their early fit (``--starts 4``, 20 frames; same cells): on walking-s1
and walking-s2 the mirrored stride ranks below the right pose (early fit -10.05 against -9.39,
-9.31 against -9.13), so the ranking would pick a run tracked at 81.7 and 77.1 mm instead of
423.5 and 362.6; but even those starts are 61-73 mm off the truth's root (along the line of
sight), and cost 50 mm over the run against the true start (26.4, 26.8; its early fit -8.84,
-8.75 beats every found start). On jogging-s0 the best early fit (-9.51) is the worst run (153.5
mm, against 107.2 for the first start and 54.1 from the truth). A start from one frame would need
the depth pinned better than the likelihood pins it.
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
                 camera: Camera, settings: LikelihoodSettings = LikelihoodSettings(),
                 starts: int = 1) -> list[tuple[np.ndarray, RootStart]]:
    """The poses among ``poses`` (N, D), e.g. the model's training poses, with the floor
    position and heading, that best explain the first frame, best first (``starts`` of them,
    from coarse hypotheses at least 10 training frames or 30 degrees apart). Coarse: up to 120
    of the poses x 24 headings x 5 x 5 offsets of 150 mm around the feet's floor point; then
    three times every pose x 5 headings x 5 x 5 offsets around the last best (10, 5, 2.5
    degrees apart; 50, 25, 12.5 mm), with the body fitted there."""
    poses = np.asarray(poses, dtype=float).reshape(len(poses), -1)
    centre = floor_point(observation.foreground, camera)
    raw = BodyModel.from_markers(spec.markers(poses[:1], centre[None], np.zeros(1))[0])
    step = max(1, int(np.ceil(len(poses) / COARSE_POSES)))
    headings = np.arange(COARSE_HEADINGS) * (2.0 * np.pi / COARSE_HEADINGS)
    coarse = _ranked(spec, poses, np.arange(0, len(poses), step), _grid(centre, COARSE_MM),
                     headings, observation, camera, raw, settings)
    kept: list[tuple[int, np.ndarray, float, float]] = []
    for pick, ground, heading, score in coarse:
        if all(abs(pick - k[0]) >= 10 or abs(np.angle(np.exp(1j * (heading - k[2]))))
               >= np.deg2rad(30.0) for k in kept):
            kept.append((pick, ground, heading, score))
        if len(kept) == starts:
            break
    found = []
    for pick, ground, heading, _ in kept:
        for shrink in 0.5 ** np.arange(FINE_ROUNDS):
            marks = spec.markers(poses[pick][None], ground[None], np.array([heading]))[0]
            body = calibrate_body(BodyModel.from_markers(marks), marks, observation, camera,
                                  settings)
            pick, ground, heading, score = _ranked(
                spec, poses, np.arange(len(poses)), _grid(ground, shrink * FINE_MM),
                heading + shrink * FINE_HEADINGS_RAD, observation, camera, body, settings,
                top=1)[0]
        found.append((score, poses[pick], RootStart(x=float(ground[0]), z=float(ground[1]),
                                                   heading=float(np.angle(np.exp(1j * heading))))))
    found.sort(key=lambda f: -f[0])
    return [(pose, root) for _, pose, root in found]


def _grid(around: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(len(offsets)^2, 2) floor points on a square grid of offsets around ``around``."""
    dx, dz = np.meshgrid(offsets, offsets, indexing="ij")
    return around + np.stack([dx.ravel(), dz.ravel()], axis=1)


def _ranked(spec: FeatureSpec, poses: np.ndarray, which: np.ndarray, grounds: np.ndarray,
            headings: np.ndarray, observation: Observation, camera: Camera, body: BodyModel,
            settings: LikelihoodSettings, top: int = 2000
            ) -> list[tuple[int, np.ndarray, float, float]]:
    """The ``top`` most likely (pose index, ground, heading, log-likelihood) of ``which`` x
    ``grounds`` x ``headings``, best first, scored in chunks."""
    n_g, n_h = len(grounds), len(headings)
    total = len(which) * n_g * n_h
    scores = np.empty(total)
    for start in range(0, total, CHUNK):
        i = np.arange(start, min(start + CHUNK, total))
        pose_i, rest = np.divmod(i, n_g * n_h)
        ground_i, heading_i = np.divmod(rest, n_h)
        markers = spec.markers(poses[which[pose_i]], grounds[ground_i], headings[heading_i])
        scores[i] = log_likelihood(markers, observation, camera, body, settings)
    order = np.argsort(-scores, kind="stable")[:top]
    pose_i, rest = np.divmod(order, n_g * n_h)
    ground_i, heading_i = np.divmod(rest, n_h)
    return [(int(which[p]), grounds[g], float(headings[h]), float(scores[o]))
            for p, g, h, o in zip(pose_i, ground_i, heading_i, order, strict=True)]


def early_fit(run, capture, spec: FeatureSpec, frames: int) -> float:
    """Mean log-likelihood of a run's estimate over its first ``frames`` frames, for a body
    fitted to its first estimate (what a tracker could compare starts by, without truth)."""
    markers = np.asarray(run["estimate_markers"], dtype=float)
    first = capture.observation(0)
    body = calibrate_body(BodyModel.from_markers(markers[0]), markers[0], first, capture.camera)
    return float(np.mean([log_likelihood(markers[t:t + 1], capture.observation(t),
                                         capture.camera, body)[0] for t in range(frames)]))


def main(argv: list[str]) -> None:
    import argparse

    from gpdmgraph.graph.io import load_model
    from gpdmgraph.track.filter import fit_root, true_poses
    from gpdmgraph.track.session import InitialPose, track_bundle
    from gpdmgraph.track.settings import FilterSettings
    from gpdmgraph.vision.bundle import CaptureBundle

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", help="a gpdmgraph experiment tracking folder")
    parser.add_argument("cells", nargs="+", help="cells, e.g. walking-s0")
    parser.add_argument("--starts", type=int, default=1,
                        help="hypotheses tracked per cell (best first; default 1)")
    parser.add_argument("--early", type=int, default=20,
                        help="frames whose fit of the estimate ranks the starts (default 20)")
    args = parser.parse_args(argv)
    for cell in args.cells:
        protocol, seed = cell.rsplit("-s", 1)
        bundle = f"{args.results}/cells/{cell}-bundle"
        model_path = f"{args.results}/cells/{protocol}-graph-s{seed}.gpdmgraph.npz"
        model = load_model(model_path)
        from_truth = track_bundle(bundle, model_path, "graph", FilterSettings(), 0)
        with CaptureBundle.open(bundle) as capture:
            pose = true_poses(capture.truth, model.spec)[0]
            truth = fit_root(model.spec.markers(pose[None], np.zeros((1, 2)), np.zeros(1))[0],
                             capture.truth.markers[0])
            start = time.perf_counter()
            found = locate_start(model.spec, model.training_poses(), capture.observation(0),
                                 capture.camera, starts=args.starts)
            seconds = time.perf_counter() - start
            print(f"{cell}: {len(found)} starts located in {seconds:.1f} s; from the true "
                  f"start {from_truth['error_mm'].mean():.1f} mm (early fit "
                  f"{early_fit(from_truth, capture, model.spec, args.early):.2f})", flush=True)
            for rank, (pose_found, root) in enumerate(found):
                run = track_bundle(bundle, model_path, "graph", FilterSettings(), 0, None,
                                   InitialPose(pose_found, root))
                off = np.hypot(root.x - truth.x, root.z - truth.z)
                turn = np.angle(np.exp(1j * (root.heading - truth.heading)))
                print(f"  start {rank}: ground off {off:.0f} mm, heading off {turn:+.2f} rad, "
                      f"pose Eq. 8 "
                      f"{pose_distance(model.spec, pose_found[None], pose[None])[0, 0]:.3f}; "
                      f"early fit {early_fit(run, capture, model.spec, args.early):.2f}, tracked "
                      f"{run['error_mm'].mean():.1f} mm", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
