"""Does the true pose beat every single-limb turn, and which lost turns could any image tell?

Renders the walking test capture (CMU 07_05 frames 1-150 at 60 Hz, the default camera) and, for
every third frame, turns each of the 8 limb segments by +-20 degrees about its joint, across the
line of sight (as ``tests/test_likelihood.py``); a turned upper arm or thigh carries the rest of
its limb along. For each turn it scores the turned markers against the
true ones with the likelihood, and renders the turned body noise-free to count the pixels the turn
changes in the image. A turn that changes (almost) no pixel is one no image likelihood can see:
the limb stays hidden behind the body.

    python benchmarks/limb_turns.py [--azimuth 30] [--picture docs/limb_turns_lost.png]

``--azimuth`` turns the camera (``Camera.default_for``; 30 is the default view, 90 looks along
the path).

With ``--picture`` it also draws the lost turns: the video frame, the true cones (green) and the
turned segment's cones (orange), each titled with the pixels the turn changes and by how much
the turned pose out-scored the truth.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from gpdmgraph import datasets
from gpdmgraph.atomic import save_figure
from gpdmgraph.motion import landmark_indices
from gpdmgraph.motion.rotations import turn_limbs
from gpdmgraph.track.capture import render_motion
from gpdmgraph.vision.body import BodyModel
from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.likelihood import log_likelihood, project_cones
from gpdmgraph.vision.render import RenderSettings, body_scale, render_frame

# limb: (joint landmark it turns about, landmarks that move with it: markers, then hand or toe)
LIMBS = {"lupperarm": (3, [4, 5, 16]), "llowerarm": (4, [5, 16]), "rupperarm": (6, [7, 8, 17]),
         "rlowerarm": (7, [8, 17]), "lthigh": (9, [10, 11, 18]), "lcalf": (10, [11, 18]),
         "rthigh": (12, [13, 14, 19]), "rcalf": (13, [14, 19])}
CHANGED_PX = (0, 50, 100, 200)


def turns(landmarks: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """(16, 20, 3): each limb turned by +20 and -20 degrees, across the line of sight."""
    return turn_limbs(landmarks, LIMBS.values(), eye)


def outlines(markers: np.ndarray, camera, body: BodyModel) -> np.ndarray:
    """(10, 4, 2) px corners of the 10 projected cones of one pose (markers (15, 3))."""
    return project_cones(markers[None], camera, body).corners()[0]


def draw_lost(lost: list[tuple], bundle: CaptureBundle, body: BodyModel, path: str) -> None:
    """A grid of the lost turns: frame crop, true cones green, the turned segment orange."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    segment_cone = {name: i + 2 for i, name in enumerate(LIMBS)}   # cones 2-9 follow LIMBS
    shown = lost[:12]
    columns = min(6, len(shown))
    rows = -(-len(shown) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(2.2 * columns, 3.4 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (t, name, turned, px, margin) in zip(axes.ravel(), shown, strict=False):
        true_outline = outlines(bundle.truth.markers[t], bundle.camera, body)
        turned_outline = outlines(turned, bundle.camera, body)
        corners = np.concatenate([true_outline, turned_outline]).reshape(-1, 2)
        (x0, y0), (x1, y1) = corners.min(axis=0) - 15, corners.max(axis=0) + 15
        ax.imshow(cv2.cvtColor(bundle.frame(t), cv2.COLOR_BGR2RGB))
        for polygon in true_outline:
            ax.add_patch(Polygon(polygon, closed=True, fill=False, ec="#2ca02c", lw=0.8))
        ax.add_patch(Polygon(turned_outline[segment_cone[name[:-1]]], closed=True, fill=False,
                             ec="#ff7f0e", lw=1.6))
        ax.set_xlim(x0, x1)
        ax.set_ylim(y1, y0)
        ax.set_title(f"frame {t}, {name}\n{px} px changed, +{margin:.3f} log L", fontsize=8)
    fig.suptitle("Single-limb turns that out-score the true pose (green: truth, orange: turned)",
                 fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
    print(f"picture: {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--azimuth", type=float, default=30.0,
                        help="camera azimuth in degrees (default 30, the default camera)")
    parser.add_argument("--picture", metavar="PNG", help="draw the lost turns to this file")
    args = parser.parse_args()
    picture, azimuth = args.picture, args.azimuth
    motion = datasets.protocol("walking").test_motion()
    landmarks = motion.joint_positions()[:, landmark_indices(motion.skeleton)]
    scale = body_scale(landmarks)
    quiet, rng = RenderSettings(noise_sigma=0.0), np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        bundle = CaptureBundle.open(render_motion(motion, Path(tmp) / "walk", seed=0,
                                                       azimuth_deg=azimuth))
        camera = bundle.camera
        background = cv2.imread(str(bundle.path / "background.png")).astype(np.float32)
        body = BodyModel.from_markers(landmarks[:, :15])
        wins, changed, margins, turned = [], [], [], []
        for t in range(0, len(landmarks), 3):
            variants = turns(landmarks[t], camera.center)
            markers = np.concatenate([landmarks[t][None, :15], variants[:, :15]])
            ll = log_likelihood(markers, bundle.observation(t), camera, body)
            wins.append(ll[0] > ll[1:])
            margins.append(ll[1:] - ll[0])
            turned.append(variants[:, :15])
            image, _ = render_frame(landmarks[t], camera, background, rng, quiet, scale)
            changed.append([int((np.abs(render_frame(v, camera, background, rng, quiet, scale)[0]
                                        .astype(int) - image.astype(int)).max(axis=-1) > 12).sum())
                            for v in variants])
        wins, changed = np.array(wins), np.array(changed)
        names = [f"{name}{'+-'[k]}" for name in LIMBS for k in (0, 1)]
        lost = [(t * 3, names[j], turned[t][j], changed[t, j], margins[t][j])
                for t, j in zip(*np.nonzero(~wins), strict=True)]
        if picture is not None and lost:
            draw_lost(sorted(lost, key=lambda item: -item[3]), bundle, body, picture)
    print(f"per (frame, limb, direction): truth wins {wins.mean():.3f}")
    print(f"frames where truth beats all 16 turns: {wins.all(axis=1).mean():.2f}")
    whole = [2 * i + k for i, name in enumerate(LIMBS) for k in (0, 1)
             if name.endswith(("upperarm", "thigh"))]
    print(f"  turning whole limbs only (arm at the shoulder, leg at the hip): "
          f"{wins[:, whole].all(axis=1).mean():.2f}")
    print(f"  frames with a turn that changes no pixel: {(changed == 0).any(axis=1).sum()} of "
          f"{len(changed)}")
    for px in CHANGED_PX:
        seen = changed > px
        frames = np.mean([w[s].all() for w, s in zip(wins, seen, strict=True)])
        print(f"  counting only turns that change > {px:3d} px: {frames:.2f} "
              f"({seen.sum()} of {seen.size} turns)")
    print("lost turns (frame, limb, changed px):",
          ", ".join(f"{f} {n} {c}" for f, n, _, c, _ in lost))


if __name__ == "__main__":
    main()
