"""Where the walking root error comes from: the feet's height sets the depth (issue #12).

    python benchmarks/root_depth.py RESULTS PROTOCOL METHOD --seeds 0 1 ... [--repeats R]
        [--frames CELL]

``RESULTS`` is a ``gpdmgraph experiment tracking --out RESULTS`` folder. Prints:

1. **levels**: for each latent space of the first cell's model, the median (and 10th
   percentile) of the lowest ankle marker's height over its training frames, and its mean
   ground speed: how high each space's feet stand, that is where its take's floor was;
2. **runs**: each cell's render tracked with its saved model and R filter seeds (as
   ``benchmarks/retrack.py``): the mean error, the pelvis error on the ground along the
   camera's line of sight (signed mean, + = further from the camera) and across it (mean of
   the absolute value), the estimate's lowest ankle height minus the truth's (mean), and the
   least-squares slope of the depth error on that height error over frames. The ground
   contact term fixes where the sole is seen, so a sole ``h`` mm too high is put on the same
   line of sight, nearer the camera by about ``h`` times the camera's distance over its height
   (printed as "geometry");
3. with ``--frames CELL``: that cell's run frame by frame (every 10th): the weighted
   particles' speed scale, their ground speed against the truth's, the pelvis error along the
   walk and along the line of sight, the lowest ankle's height error and the share of
   particles that jumped since the last line.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from gpdmgraph.graph import dynamics_for
from gpdmgraph.graph.io import load_model
from gpdmgraph.track.filter import ParticleFilter
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.body import ANKLES
from gpdmgraph.vision.bundle import CaptureBundle


def sight_axes(camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors on the ground (x, z) along the line of sight and across it; the camera's
    centre (3,) mm."""
    rotation = np.asarray(camera.R, dtype=float)
    axis = rotation[2, [0, 2]] / np.hypot(*rotation[2, [0, 2]])
    centre = -rotation.T @ np.asarray(camera.t, dtype=float)
    return axis, np.array([-axis[1], axis[0]]), centre


def lowest_ankle(markers: np.ndarray) -> np.ndarray:
    return markers[..., ANKLES, 1].min(axis=-1)


def levels(model) -> list[str]:
    lines = ["levels: space, frames, lowest ankle height median (10th percentile) mm, mean "
             "ground speed mm/s"]
    for k, gpdm in enumerate(model.gpdms):
        poses = gpdm.Y_
        ankle = lowest_ankle(model.spec.markers(poses, np.zeros((len(poses), 2)),
                                                np.zeros(len(poses))))
        speed = np.hypot(poses[:, -3], poses[:, -2]).mean()
        lines.append(f"  space {k}: {len(poses):4d} frames, {np.median(ankle):5.0f} "
                     f"({np.percentile(ankle, 10):4.0f}) mm, {speed:5.0f} mm/s")
    return lines


def run_line(name: str, pf: ParticleFilter, camera) -> str:
    run = pf.run()
    estimate, truth = run["estimate_markers"], run["truth_markers"]
    along, across, centre = sight_axes(camera)
    diff = (estimate[:, 0] - truth[:, 0])[:, [0, 2]]
    depth, height = diff @ along, lowest_ankle(estimate) - lowest_ankle(truth)
    feet = truth[:, ANKLES][:, :, [0, 2]].mean(axis=1)
    geometry = np.linalg.norm(feet - centre[[0, 2]], axis=1).mean() / centre[1]
    error = np.linalg.norm(estimate - truth, axis=-1).mean()
    return (f"  {name}: {error:5.1f} mm; depth {depth.mean():+4.0f} mm, across "
            f"{np.abs(diff @ across).mean():3.0f} mm; ankle height {height.mean():+5.1f} mm; "
            f"slope {np.polyfit(height, depth, 1)[0]:+.1f} (geometry -{geometry:.1f})")


def frames(pf: ParticleFilter, camera, every: int = 10) -> list[str]:
    """The frame-by-frame table of item 3."""
    along, _, _ = sight_axes(camera)
    truth = pf.truth_markers
    fps = pf.spec.fps
    lines = ["frame  scale  speed  true  along-walk  along-sight  ankle-h  jumped"]
    jumped = 0
    while not pf.done:
        result = pf.step_stage()
        if result.stage == "likelihood":
            state = result.state
            scale = float(state.weights @ state.speed)
            speed = float(state.weights @ (state.speed * np.hypot(state.poses[:, -3],
                                                                  state.poses[:, -2])))
        if result.record is None:
            continue
        record, t = result.record, result.record.frame
        jumped += int(record.jumps.sum())
        if t % every and not pf.done:
            continue
        low, high = max(0, t - 5), min(len(truth) - 1, t + 5)
        move = truth[high, 0, [0, 2]] - truth[low, 0, [0, 2]]
        walk = move / max(np.linalg.norm(move), 1e-9)
        diff = record.estimate_markers[0, [0, 2]] - truth[t, 0, [0, 2]]
        ankle = lowest_ankle(record.estimate_markers) - lowest_ankle(truth[t])
        true_speed = np.linalg.norm(move) / max(high - low, 1) * fps
        lines.append(f"{t:5d}  {scale:5.2f}  {speed:5.0f}  {true_speed:4.0f}"
                     f"  {diff @ walk:+10.0f}  {diff @ along:+11.0f}  {ankle:+7.1f}  "
                     f"{jumped / pf.settings.particles:6.2f}")
        jumped = 0
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("protocol")
    parser.add_argument("method", choices=("graph", "gpdm", "switching"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="cells to track")
    parser.add_argument("--repeats", type=int, default=1, help="filter seeds per cell")
    parser.add_argument("--frames", type=int, help="a cell to print frame by frame")
    args = parser.parse_args()
    cells = args.results / "cells"
    kind = "gpdm" if args.method == "gpdm" else "graph"

    def tracker(seed: int, filter_seed: int, bundle: CaptureBundle) -> ParticleFilter:
        model = load_model(cells / f"{args.protocol}-{kind}-s{seed}.gpdmgraph.npz")
        return ParticleFilter(dynamics_for(model, args.method), bundle, bundle.camera,
                              settings=FilterSettings(particles=1000),
                              rng=np.random.default_rng(filter_seed))

    print("\n".join(levels(load_model(cells / f"{args.protocol}-{kind}-s{args.seeds[0]}"
                                               ".gpdmgraph.npz"))))
    print("runs: error; pelvis along the line of sight (+ further) and across; the estimate's "
          "lowest ankle minus the truth's; depth error per mm of that")
    for seed in args.seeds:
        for repeat in range(args.repeats):
            with CaptureBundle.open(cells / f"{args.protocol}-s{seed}-bundle") as bundle, \
                    tracker(seed, seed + 1000 * repeat, bundle) as pf:
                print(run_line(f"cell {seed} filter seed {seed + 1000 * repeat}", pf,
                               bundle.camera), flush=True)
    if args.frames is not None:
        with CaptureBundle.open(cells / f"{args.protocol}-s{args.frames}-bundle") as bundle, \
                tracker(args.frames, args.frames, bundle) as pf:
            pf.init()
            print(f"cell {args.frames}, frame by frame (mm/s, mm; + = ahead / further / higher)")
            print("\n".join(frames(pf, bundle.camera)))


if __name__ == "__main__":
    main()
