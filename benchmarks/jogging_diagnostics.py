"""Where jogging's error comes from, step by step (issue #12: the 50 mm target, its failed runs).

    python benchmarks/jogging_diagnostics.py RESULTS [--protocol jogging] [--track 0 1 2]
        [--repeats R] [--filter KEY=VALUE ...]

``RESULTS`` is a ``gpdmgraph experiment tracking --out RESULTS`` folder (its ``cells/`` hold every
cell's saved run, model and render). Prints:

1. **saved runs, over time**: for each method, per 20-frame window, the mean over the cells of
   the error, the pelvis error on the ground along the camera's line of sight (signed, + = too
   far) and across it, the pelvis height error, the heading error (from the hips' line), the
   pose error (markers relative to the pelvis), and the truth's pelvis speed along the line of
   sight; then every failed run (some frame > 150 mm): where it fails and how much of that
   frame's error is depth;
2. **flight and feet**: per take of the protocol (as captured, not levelled), the truth's lowest
   ankle per frame (stance level, share of frames with both feet off the ground, the highest),
   its floor contacts and the plane through them (slope, share of the heights it explains);
   on the saved runs, the depth error in flight frames against stance frames, and its
   correlation with the estimate's lowest-ankle height error (the ground term reads a sole too
   high as nearer the camera);
3. **speed**: the best particle's decoded ground speed against the truth's, per window;
4. with ``--track CELL ...``: those cells tracked again (graph, filter seeds as
   ``benchmarks/retrack.py``, ``--filter`` replacing FilterSettings fields) recording, per
   window, the particles' mean speed scale and the weighted ground speed against the truth's,
   and the true poses replayed (``--method truth``) on the same renders: the error of the pose
   part's best case.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from retrack import overrides  # noqa: E402  (the benchmark next door parses --filter alike)

from gpdmgraph import datasets  # noqa: E402
from gpdmgraph.experiments.tracking import FAILURE_MM  # noqa: E402
from gpdmgraph.graph import dynamics_for  # noqa: E402
from gpdmgraph.graph.io import load_model  # noqa: E402
from gpdmgraph.motion.level import ANKLE_MARKERS, floor_contacts, floor_plane  # noqa: E402
from gpdmgraph.motion.skeleton import marker_indices  # noqa: E402
from gpdmgraph.track.evaluate import error_split, marker_errors  # noqa: E402
from gpdmgraph.track.filter import ParticleFilter, true_poses  # noqa: E402
from gpdmgraph.track.sanity import TruthReplay  # noqa: E402
from gpdmgraph.track.settings import FilterSettings  # noqa: E402
from gpdmgraph.vision.bundle import CaptureBundle  # noqa: E402

METHODS = ("graph", "gpdm", "switching")
WINDOW = 20
"""Frames per row of the over-time tables."""
FLIGHT_MM = 30.0
"""A frame is in flight when the lowest ankle is this much above the take's stance level (the
median height of its floor contacts)."""


def sight_frame(camera_json: Path, pelvis: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit vectors (T, 2) on the ground from the camera's centre to the pelvis, and the
    camera's height (mm)."""
    cam = json.loads(camera_json.read_text())
    centre = -np.asarray(cam["R"], float).T @ np.asarray(cam["t"], float)
    ray = pelvis[:, [0, 2]] - centre[[0, 2]]
    return ray / np.linalg.norm(ray, axis=1, keepdims=True), float(centre[1])


def hips_heading(markers: np.ndarray) -> np.ndarray:
    """(T,) heading (rad) of the line from the right hip to the left hip."""
    line = markers[:, 9, [0, 2]] - markers[:, 12, [0, 2]]
    return np.arctan2(line[:, 0], line[:, 1])


def decompose(est: np.ndarray, truth: np.ndarray, ray: np.ndarray) -> dict[str, np.ndarray]:
    """Per-frame parts (T,) of a run's error: depth (signed, + = too far), across the line of
    sight (absolute), pelvis height (signed), heading (absolute, degrees), pose, total."""
    d = est[:, 0] - truth[:, 0]
    across = d[:, 0] * -ray[:, 1] + d[:, 2] * ray[:, 0]
    turn = np.angle(np.exp(1j * (hips_heading(est) - hips_heading(truth))))
    return {"error": marker_errors(est, truth),
            "depth": (d[:, [0, 2]] * ray).sum(axis=1), "across": np.abs(across),
            "height": d[:, 1], "heading": np.degrees(np.abs(turn)),
            "pose": marker_errors(est - est[:, :1], truth - truth[:, :1]),
            "ankle": est[:, ANKLE_MARKERS, 1].min(axis=1) - truth[:, ANKLE_MARKERS, 1].min(axis=1)}


def saved_runs(cells: Path, protocol: str) -> dict[str, list[dict[str, np.ndarray]]]:
    out = {}
    for method in METHODS:
        runs = []
        for run_path in sorted(cells.glob(f"{protocol}-{method}-s*.run.npz")):
            seed = int(run_path.name.split("-s")[-1].split(".")[0])
            run = np.load(run_path)
            truth = run["truth_markers"]
            ray, _ = sight_frame(cells / f"{protocol}-s{seed}-bundle" / "camera.json",
                                 truth[:, 0])
            parts = decompose(run["estimate_markers"], truth, ray)
            true_v = np.gradient(truth[:, 0, [0, 2]], axis=0)
            parts["true_ray_speed"] = (true_v * ray).sum(axis=1)
            parts["seed"] = seed
            parts["decoded_speed"] = np.hypot(*run["estimate_pose"][:, -3:-1].T)
            poses = np.load(cells / f"{protocol}-s{seed}-bundle" / "truth.npz")["poses"]
            parts["true_speed"] = np.hypot(*poses[:, -3:-1].T)
            runs.append(parts)
        out[method] = runs
    return out


def over_time(runs: dict[str, list[dict[str, np.ndarray]]], fps: float) -> list[str]:
    lines = ["1. saved runs over time (mean over cells; mm, degrees; depth + = too far)"]
    for method, cell_runs in runs.items():
        lines.append(f"  {method}: frames  error  depth [min, max]  across  height  heading  pose"
                     "  true speed along sight (mm/s)")
        n = len(cell_runs[0]["error"])
        for start in range(0, n, WINDOW):
            w = slice(start, start + WINDOW)
            mean = {key: float(np.mean([r[key][w].mean() for r in cell_runs]))
                    for key in ("error", "depth", "across", "height", "heading", "pose",
                                "true_ray_speed")}
            depths = [r["depth"][w].mean() for r in cell_runs]
            lines.append(f"    {start:3d}-{min(n, start + WINDOW) - 1:3d}  {mean['error']:5.1f}"
                         f"  {mean['depth']:+6.1f} [{min(depths):+5.0f}, {max(depths):+5.0f}]"
                         f"  {mean['across']:5.1f}  {mean['height']:+5.1f}  "
                         f"{mean['heading']:5.1f}  {mean['pose']:5.1f}  "
                         f"{mean['true_ray_speed'] * fps:+6.0f}")
        for r in cell_runs:
            bad = np.flatnonzero(r["error"] > FAILURE_MM)
            if len(bad):
                worst = int(np.argmax(r["error"]))
                lines.append(f"    failed: cell {r['seed']}, frames {bad[0]}-{bad[-1]} over "
                             f"{FAILURE_MM:.0f} mm, worst {worst} ({r['error'][worst]:.0f} mm: "
                             f"depth {r['depth'][worst]:+.0f}, across "
                             f"{r['across'][worst]:.0f}, pose {r['pose'][worst]:.0f})")
    return lines


def takes_feet(protocol: str, fps: float) -> list[str]:
    proto = datasets.protocol(protocol)
    lines = ["2. flight and feet, per take as captured: stance level (median contact height), "
             f"frames in flight (lowest ankle > stance + {FLIGHT_MM:.0f} mm), highest lowest "
             "ankle; contacts: count, height sd, plane slope (mm/m), share explained"]
    for clip in (*proto.train, proto.test):
        motion = datasets.load(clip.name, fps=fps, level=False)
        markers = motion.joint_positions()[:, marker_indices(motion.skeleton)]
        low = markers[:, ANKLE_MARKERS, 1].min(axis=1)
        contacts = floor_contacts(motion)
        gradient, explained = floor_plane(contacts)
        stance = float(np.median(contacts[:, 1]))
        lines.append(f"  {clip.name}: stance {stance:5.0f} mm, flight "
                     f"{np.mean(low > stance + FLIGHT_MM):4.0%} of {len(low)} frames, highest "
                     f"{low.max():4.0f} mm; contacts {len(contacts)}, sd "
                     f"{contacts[:, 1].std():4.1f} mm, slope {np.hypot(*gradient) * 1000:4.1f}"
                     f" mm/m, explained {explained:.2f}")
    return lines


def flight_runs(runs: dict[str, list[dict[str, np.ndarray]]], cells: Path, protocol: str
                ) -> list[str]:
    truth = np.load(cells / f"{protocol}-s0-bundle" / "truth.npz")["markers"]
    low = truth[:, ANKLE_MARKERS, 1].min(axis=1)
    flight = low > np.percentile(low, 25) + FLIGHT_MM
    lines = [f"  the test render: {flight.sum()} of {len(low)} frames in flight (lowest ankle "
             f"{FLIGHT_MM:.0f} mm above its lower quartile); saved runs: mean depth error in "
             "flight / stance frames, lowest-ankle error in flight / stance, correlation of "
             "depth error with lowest-ankle error over frames (median over cells)"]
    for method, cell_runs in runs.items():
        d_f = np.mean([r["depth"][flight].mean() for r in cell_runs])
        d_s = np.mean([r["depth"][~flight].mean() for r in cell_runs])
        a_f = np.mean([r["ankle"][flight].mean() for r in cell_runs])
        a_s = np.mean([r["ankle"][~flight].mean() for r in cell_runs])
        corr = np.median([np.corrcoef(r["depth"], r["ankle"])[0, 1] for r in cell_runs])
        lines.append(f"    {method}: depth {d_f:+5.1f} / {d_s:+5.1f} mm, ankle {a_f:+5.1f} / "
                     f"{a_s:+5.1f} mm, correlation {corr:+.2f}")
    return lines


def decoded_speed(runs: dict[str, list[dict[str, np.ndarray]]]) -> list[str]:
    lines = ["3. the best particle's decoded ground speed / the true pose's, per window "
             "(median over cells)"]
    for method, cell_runs in runs.items():
        n = len(cell_runs[0]["error"])
        ratios = [np.median([r["decoded_speed"][s:s + WINDOW].mean()
                             / r["true_speed"][s:s + WINDOW].mean() for r in cell_runs])
                  for s in range(0, n, WINDOW)]
        lines.append(f"  {method}: " + " ".join(f"{x:.2f}" for x in ratios))
    return lines


def tracked(cells: Path, protocol: str, seeds: list[int], repeats: int,
            settings: FilterSettings) -> list[str]:
    lines = [f"4. tracked again (graph, {settings.particles} particles): per window, the "
             "particles' mean speed scale, their weighted ground speed / the truth's, depth "
             "error (mm); then the true poses replayed on the same render"]
    for seed in seeds:
        model = load_model(cells / f"{protocol}-graph-s{seed}.gpdmgraph.npz")
        for repeat in range(repeats):
            with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle, \
                    ParticleFilter(dynamics_for(model, "graph"), bundle, bundle.camera,
                                   settings=settings,
                                   rng=np.random.default_rng(seed + 1000 * repeat)) as pf:
                pf.init()
                scale, speed = [], []
                while not pf.done:
                    pf.step()
                    st = pf.state
                    scale.append(st.speed.mean())
                    speed.append(np.mean(st.speed * np.hypot(st.poses[:, -3], st.poses[:, -2])))
                est = np.stack([r.estimate_markers for r in pf.records])
                truth = pf.truth_markers
            ray, _ = sight_frame(cells / f"{protocol}-s{seed}-bundle" / "camera.json",
                                 truth[:, 0])
            parts = decompose(est, truth, ray)
            true_speed = np.linalg.norm(np.gradient(truth[:, 0, [0, 2]], axis=0), axis=1) \
                * pf.spec.fps
            rows = []
            for s in range(0, len(est), WINDOW):
                w = slice(s, s + WINDOW)
                ratio = np.mean(speed[w]) / true_speed[w].mean()
                rows.append(f"{np.mean(scale[w]):.2f}/{ratio:.2f}/{parts['depth'][w].mean():+.0f}")
            lines.append(f"  cell {seed} filter seed {seed + 1000 * repeat}: "
                         f"{parts['error'].mean():5.1f} mm  " + "  ".join(rows))
        with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle:
            spec = model.spec
            replay = TruthReplay(spec, true_poses(bundle.truth, spec))
            with ParticleFilter(replay, bundle, bundle.camera, settings=settings,
                                rng=np.random.default_rng(seed)) as pf:
                run = pf.run()
            root, pose = error_split(run["estimate_markers"], run["truth_markers"])
            error = marker_errors(run["estimate_markers"], run["truth_markers"]).mean()
            lines.append(f"  cell {seed} true poses replayed: {error:.1f} mm (root {root:.1f}, "
                         f"pose {pose:.1f})")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--protocol", default="jogging")
    parser.add_argument("--track", type=int, nargs="*", default=[], metavar="CELL",
                        help="cells to track again, recording the speed scales")
    parser.add_argument("--repeats", type=int, default=1, help="filter seeds per tracked cell")
    parser.add_argument("--filter", dest="filter_settings", nargs="*", default=[],
                        metavar="KEY=VALUE", help="numeric FilterSettings fields to replace")
    args = parser.parse_args()
    cells = args.results / "cells"
    if not cells.is_dir():
        raise SystemExit(f"{cells}: no such folder (give a tracking experiment's --out)")
    fps = float(json.loads(next(cells.glob(f"{args.protocol}-s*-bundle/meta.json")).read_text())
                ["fps"])
    runs = saved_runs(cells, args.protocol)
    print("\n".join(over_time(runs, fps)))
    print("\n".join(takes_feet(args.protocol, fps)))
    print("\n".join(flight_runs(runs, cells, args.protocol)))
    print("\n".join(decoded_speed(runs)), flush=True)
    if args.track:
        settings = FilterSettings(particles=1000, **overrides(args.filter_settings,
                                                              FilterSettings, "--filter"))
        print("\n".join(tracked(cells, args.protocol, args.track, args.repeats, settings)))


if __name__ == "__main__":
    main()
