"""Where the filter's root error comes from, step by step (issue #12).

Renders the test captures of the gesture v2 and walking v2 protocols (render seed 0) and measures:

1. **integration**: the true pose vectors' velocity terms (forward, sideways, heading rate),
   integrated from the fitted first-frame root with no noise, against the true pelvis path;
2. **replay**: the sanity mode (the true poses replayed, the root moved by their velocity terms
   and diffusing as in every run), for several root noises, with the soles stopped at the floor
   (``BodyModel.floor_mm``, now) and without (before): error, root error, and the root error
   split into the camera's depth direction and across it, over frames;
3. **likelihood**: how well the likelihood pins the body in depth: the true pose moved along
   the camera's line of sight (on the ground) and across it, the drop of the log-likelihood,
   and where along the line of sight the likelihood peaks;
4. with an experiment folder (``gpdmgraph experiment tracking --out DIR``): **true root**, each
   cell's run tracked again with the particles' root set to the true root every frame, against
   the filter's own root: how much of the error the root is.

    python benchmarks/root_diagnostics.py [EXPERIMENT_DIR] [--seeds 1 2]
    python benchmarks/root_diagnostics.py EXPERIMENT_DIR --floor-pairs

``--floor-pairs`` tracks every cell of the experiment with each method and three filter seeds,
with the soles stopped at the floor and without: the paired effect of the floor on tracking.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from gpdmgraph import datasets
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.track.capture import render_motion
from gpdmgraph.track.evaluate import error_split, marker_errors
from gpdmgraph.track.filter import ParticleFilter, fit_root, true_poses
from gpdmgraph.track.sanity import TruthReplay
from gpdmgraph.track.session import make_dynamics
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.body import BodyModel
from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.calibrate import calibrate_body
from gpdmgraph.vision.likelihood import likelihood_terms

PROTOCOLS = ("gesture", "walking")
SHIFTS_MM = np.arange(-200.0, 201.0, 25.0)
REPLAY_SETTINGS = {
    "default (ground 15 mm)": FilterSettings(),
    "ground noise 5 mm": FilterSettings(ground_noise_mm=5.0),
    "ground noise 0 mm": FilterSettings(ground_noise_mm=0.0),
    "no root noise at all": FilterSettings(ground_noise_mm=0.0, heading_noise_rad=0.0,
                                           speed_noise=0.0, init_speed_spread=0.0,
                                           init_ground_noise_mm=0.0, init_heading_noise_rad=0.0),
}
FLOORS = {"soles stop at the floor (now)": 0.0, "soles below the floor (before)": None}


def ground_sight(camera) -> np.ndarray:
    """(2,) unit vector on the ground (x, z) along the camera's line of sight."""
    axis = np.asarray(camera.R, dtype=float)[2, [0, 2]]
    return axis / np.hypot(axis[0], axis[1])


def true_root(bundle: CaptureBundle, spec: FeatureSpec, poses: np.ndarray):
    """Ground path (T, 2) and headings (T,) of the true poses' velocity terms, integrated from
    the root fitted to the first frame's true markers."""
    start = fit_root(spec.markers(poses[:1], np.zeros((1, 2)), np.zeros(1))[0],
                     bundle.truth.markers[0])
    return spec.integrate_root(poses, start)


def split(estimate: np.ndarray, truth: np.ndarray, sight: np.ndarray) -> tuple[np.ndarray, ...]:
    """Pelvis error on the ground (T, 2) split into along the line of sight and across it."""
    diff = (estimate[:, 0] - truth[:, 0])[:, [0, 2]]
    return diff @ sight, diff @ np.array([-sight[1], sight[0]])


def body_for(bundle: CaptureBundle, floor: float | None) -> BodyModel:
    """The body the filter calibrates on the first frame, with a given floor."""
    markers = bundle.truth.markers[0]
    body = replace(BodyModel.from_markers(markers), floor_mm=floor)
    return calibrate_body(body, markers, bundle.observation(0), bundle.camera)


def integration(bundle: CaptureBundle) -> str:
    spec = FeatureSpec.from_arrays(bundle.truth.extra)
    poses = true_poses(bundle.truth, spec)
    ground, heading = true_root(bundle, spec, poses)
    markers = spec.markers(poses, ground, heading)
    pelvis = np.linalg.norm((markers[:, 0] - bundle.truth.markers[:, 0])[:, [0, 2]], axis=1)
    path = np.linalg.norm(np.diff(bundle.truth.markers[:, 0, [0, 2]], axis=0), axis=1).sum()
    turn = np.ptp(heading)
    return (f"  integration of the true velocity terms: pelvis off by {pelvis.max():.3f} mm at "
            f"most (path {path:.0f} mm long, heading range {turn:.2f} rad), all markers "
            f"{marker_errors(markers, bundle.truth.markers).max():.3f} mm")


def replay(bundle: CaptureBundle, seeds: list[int]) -> list[str]:
    spec = FeatureSpec.from_arrays(bundle.truth.extra)
    poses = true_poses(bundle.truth, spec)
    sight = ground_sight(bundle.camera)
    truth = bundle.truth.markers
    lines = [f"  replay (true poses), mean over seeds {seeds}: error, root / pose, mean |depth| "
             "/ |across|, depth error at frames 30, 60, 90, last (mm; + = too far)"]
    for floor_name, floor in FLOORS.items():
        body = body_for(bundle, floor)
        for name, settings in REPLAY_SETTINGS.items():
            rows = []
            for seed in seeds:
                with ParticleFilter(TruthReplay(spec, poses), bundle, bundle.camera, body,
                                    settings, np.random.default_rng(seed)) as pf:
                    pf.init()
                    est = pf.run()["estimate_markers"]
                depth, across = split(est, truth, sight)
                frames = [min(t, len(depth) - 1) for t in (30, 60, 90, len(depth) - 1)]
                rows.append([marker_errors(est, truth).mean(), *error_split(est, truth),
                             np.abs(depth).mean(), np.abs(across).mean(), *depth[frames]])
            m = np.mean(rows, axis=0)
            lines.append(f"    {floor_name:31s} {name:22s} {m[0]:6.1f}  {m[1]:6.1f} / {m[2]:4.1f}"
                         f"  {m[3]:6.1f} / {m[4]:5.1f}   {m[5]:+5.0f} {m[6]:+5.0f} {m[7]:+5.0f} "
                         f"{m[8]:+5.0f}")
    return lines


def likelihood(bundle: CaptureBundle) -> list[str]:
    camera, truth = bundle.camera, bundle.truth.markers
    sight = ground_sight(camera)
    along = np.array([sight[0], 0.0, sight[1]])
    across = np.array([-sight[1], 0.0, sight[0]])
    pick = [int(np.argmin(np.abs(SHIFTS_MM - v))) for v in (-200, -100, -50, 50, 100, 200)]
    lines = ["  likelihood of the true pose moved by -200, -100, -50, +50, +100, +200 mm "
             "(change of the log-likelihood, mean over every 15th frame), and the median shift "
             "along the line of sight where it peaks"]
    for floor_name, floor in FLOORS.items():
        body = body_for(bundle, floor)
        drops = {"depth": [], "across": []}
        peaks = {"full": [], "outline": [], "ground": []}
        for t in range(0, len(truth), 15):
            obs = bundle.observation(t)
            for axis, direction in (("depth", along), ("across", across)):
                moved = truth[t][None] + SHIFTS_MM[:, None, None] * direction[None, None]
                terms = likelihood_terms(moved, obs, camera, body)
                outline = 12.0 * (terms["edge"] + terms["outside"] + terms["uncovered"])
                full = outline + 12.0 * terms["ground"]
                drops[axis].append(full[len(SHIFTS_MM) // 2] - full)
                if axis == "depth":
                    for name, cost in (("full", full), ("outline", outline),
                                       ("ground", terms["ground"])):
                        peaks[name].append(SHIFTS_MM[int(np.argmin(cost))])
        for axis in ("depth", "across"):
            d = np.mean(drops[axis], axis=0)[pick]
            lines.append(f"    {floor_name:31s} {axis:6s} " + " ".join(f"{v:6.1f}" for v in d))
        full, outline, ground = (np.median(peaks[k]) for k in ("full", "outline", "ground"))
        lines.append(f"    {floor_name:31s} peak along the line of sight: full {full:+.0f} mm, "
                     f"outline terms {outline:+.0f} mm, ground term {ground:+.0f} mm")
    return lines


class TrueRootFilter(ParticleFilter):
    """The filter with every particle's root set to the true root after each root move: the
    error that is left is the pose's."""

    def _intra_transition(self) -> None:
        super()._intra_transition()
        if not hasattr(self, "_root_path"):
            self._root_path = true_root(self.observations, self.spec, self.truth_poses)
        ground, heading = self._root_path
        t = min(self.frame + 1, len(heading) - 1)
        self._state["ground"][:] = ground[t]
        self._state["heading"][:] = heading[t]


def depth_peak(bundle: CaptureBundle, spec: FeatureSpec, poses: np.ndarray) -> float:
    """Median over every 5th frame of where along the line of sight the likelihood of the pose
    vectors (T, D), placed at the true root, peaks (mm, + = further from the camera)."""
    ground, heading = true_root(bundle, spec, true_poses(bundle.truth, spec))
    sight = ground_sight(bundle.camera)
    along = np.array([sight[0], 0.0, sight[1]])
    body = body_for(bundle, 0.0)
    peaks = []
    for t in range(0, len(poses), 5):
        markers = spec.markers(poses[t:t + 1], ground[t:t + 1], heading[t:t + 1])[0]
        moved = markers[None] + SHIFTS_MM[:, None, None] * along[None, None]
        terms = likelihood_terms(moved, bundle.observation(t), bundle.camera, body)
        cost = sum(terms.values())
        peaks.append(SHIFTS_MM[int(np.argmin(cost))])
    return float(np.median(peaks))


def true_root_runs(out_dir: Path) -> list[str]:
    lines = ["true root: the experiment's cells tracked with the filter's root and with the true "
             "root (mean error, root / pose, mm); where the likelihood of the tracked poses (the "
             "best particle's, with the filter's root) peaks along the line of sight when they "
             "are put at the true root (the true poses peak within a few mm of it)"]
    cells = out_dir / "cells"
    for bundle_path in sorted(cells.glob("*-bundle")):
        protocol, seed = bundle_path.name.rsplit("-", 2)[0], int(bundle_path.name.split("-s")[-1]
                                                                  .split("-")[0])
        for method in ("graph", "gpdm"):
            kind = "gpdm" if method == "gpdm" else "graph"
            model = cells / f"{protocol}-{kind}-s{seed}.gpdmgraph.npz"
            if not model.is_file():
                continue
            row = []
            for kind_of_filter in (ParticleFilter, TrueRootFilter):
                with CaptureBundle.open(bundle_path) as bundle:
                    dynamics = make_dynamics(model, method, bundle)
                    with kind_of_filter(dynamics, bundle, bundle.camera,
                                        settings=FilterSettings(),
                                        rng=np.random.default_rng(seed)) as pf:
                        pf.init()
                        run = pf.run()
                    if kind_of_filter is ParticleFilter:
                        peak = depth_peak(bundle, dynamics.spec, run["estimate_pose"])
                est, truth = run["estimate_markers"], run["truth_markers"]
                root, pose = error_split(est, truth)
                row.append(f"{marker_errors(est, truth).mean():6.1f} ({root:5.1f} / {pose:5.1f})")
            lines.append(f"  {protocol:8s} {method:5s} seed {seed}: filter's root {row[0]}, "
                         f"true root {row[1]}; tracked poses peak {peak:+.0f} mm")
    return lines


def first_frame_body(bundle: CaptureBundle, spec: FeatureSpec, floor: float | None
                     ) -> BodyModel:
    """The body ``ParticleFilter.init`` calibrates from the first true pose, with a floor."""
    pose = true_poses(bundle.truth, spec)[0]
    root = fit_root(spec.markers(pose[None], np.zeros((1, 2)), np.zeros(1))[0],
                    bundle.truth.markers[0])
    markers = spec.markers(pose[None], np.array([[root.x, root.z]]), np.array([root.heading]))[0]
    body = replace(BodyModel.from_markers(markers), floor_mm=floor)
    return calibrate_body(body, markers, bundle.observation(0), bundle.camera)


def floor_pairs(out_dir: Path, offsets: tuple[int, ...] = (0, 100, 200)) -> list[str]:
    """Each cell x method x filter seed (cell seed + offset) tracked with the soles stopped at
    the floor and without: the paired difference per protocol."""
    from gpdmgraph.experiments.statistics import bootstrap_interval

    cells = out_dir / "cells"
    diffs: dict[str, list[tuple[float, float]]] = {}
    for bundle_path in sorted(cells.glob("*-bundle")):
        protocol, cell = bundle_path.name.rsplit("-", 2)[0], int(
            bundle_path.name.split("-s")[-1].split("-")[0])
        for method in ("graph", "gpdm"):
            kind = "gpdm" if method == "gpdm" else "graph"
            model = cells / f"{protocol}-{kind}-s{cell}.gpdmgraph.npz"
            if not model.is_file():
                continue
            for offset in offsets:
                pair = []
                for floor in (None, 0.0):
                    with CaptureBundle.open(bundle_path) as bundle:
                        dynamics = make_dynamics(model, method, bundle)
                        body = first_frame_body(bundle, dynamics.spec, floor)
                        with ParticleFilter(dynamics, bundle, bundle.camera, body,
                                            FilterSettings(),
                                            np.random.default_rng(cell + offset)) as pf:
                            pf.init()
                            run = pf.run()
                    pair.append(float(marker_errors(run["estimate_markers"],
                                                    run["truth_markers"]).mean()))
                diffs.setdefault(protocol, []).append((pair[0], pair[1]))
                print(f"  {protocol:8s} {method:5s} cell {cell} seed {cell + offset}: below the "
                      f"floor {pair[0]:6.1f} mm, stopped at it {pair[1]:6.1f} mm", flush=True)
    lines = ["the floor on tracking, paired (after - before, mean [95 % bootstrap interval], "
             "pairs where after is better)"]
    for protocol, pairs in diffs.items():
        before, after = np.array(pairs).T
        lo, hi = bootstrap_interval(after - before)
        lines.append(f"  {protocol:8s} before {before.mean():6.1f} mm, after {after.mean():6.1f} "
                     f"mm: {np.mean(after - before):+6.1f} [{lo:+.1f}, {hi:+.1f}], "
                     f"{int(np.sum(after < before))}/{len(pairs)}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("experiment", nargs="?", type=Path,
                        help="an experiment folder whose cells to track with the true root")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--floor-pairs", action="store_true",
                        help="only the paired before/after of the floor on the experiment's "
                             "cells (3 filter seeds each; long)")
    args = parser.parse_args()
    if args.floor_pairs:
        if args.experiment is None:
            parser.error("--floor-pairs needs an experiment folder")
        print("\n".join(floor_pairs(args.experiment)))
        return
    with tempfile.TemporaryDirectory() as tmp:
        for protocol in PROTOCOLS:
            motion = datasets.protocol(protocol).test_motion()
            path = render_motion(motion, Path(tmp) / protocol, seed=0)
            with CaptureBundle.open(path) as bundle:
                print(f"{protocol} v2 test ({motion.n_frames} frames, render seed 0)")
                print(integration(bundle))
                print("\n".join(replay(bundle, args.seeds)))
                print("\n".join(likelihood(bundle)), flush=True)
    if args.experiment is not None:
        print("\n".join(true_root_runs(args.experiment)))


if __name__ == "__main__":
    main()
