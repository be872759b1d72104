"""Inside the filter at a small particle budget: does the graph spend its particles better (#12)?

    python benchmarks/budget_inside.py RESULTS PROTOCOL --particles 100
        [--methods graph switching gpdm] [--cells 0 1 ...] [--repeats 1] [--frames A B]
        [--out FILE.json]
    python benchmarks/budget_inside.py FILE.json      # the tables again, from an --out

The paper credits the graph's state-dependent jumps with "the efficiency of using particles".
Each cell's render is tracked as ``benchmarks/retrack.py`` does (saved model, the filter the
cell recorded, filter seed cell + 1000 x repeat) with ``particles`` replaced, recording every
inter-transition and resampling. Per run, over the frames of ``--frames`` (inclusive, 0-based;
default all):

* ``error`` / ``root`` / ``pose``: the run's 15-marker error and its split (mm, whole run);
* ``ess``: effective sample size after the likelihood over P (1: every particle counts);
* ``ancestors``: distinct particles picked by the resampling over P;
* ``truth_heads`` / ``truth_weight``: the particles' head share and weight share in the space
  of the truth's nearest training pose (Eq. 8); ``truth_empty``: frames where none is there;
* ``best_pose`` / ``mean_pose`` / ``mix_pose``: the decoded pose error to the truth (markers
  at one root, mm) of the nearest particle, of the particles on average (weighted), and of the
  particles' weighted mean markers (what the estimate does): is any particle near the truth,
  and how much the weighted mean gains on its particles by averaging them;
* ``leave``: free jumps (not a space's last frame) per frame over P;
* ``jumper_kept`` / ``stayer_kept``: the share of this frame's free jumpers, and of the
  particles that did not move, that have at least one child at the next resampling.

Then the mean over runs per method, and the first method against each other, paired run by run
(mean difference [95 % bootstrap interval]). The instrumentation changes nothing: every run's
error equals its ``retrack.py`` run to the bit.

Measured on 2026-12-22 on /work/t3/results (main at a4c5a41, tempered filter), ``--repeats 2``
(20 runs a method) unless said; graph / switching / one GPDM, and graph - switching paired:

* **Walking, 100 particles** (``... walking --particles 100 --repeats 2``): the paper's
  mechanism is there. ESS 0.651 / 0.617 / 0.572 of P (+0.035 [+0.030, +0.040]); particles in
  the truth's space 0.625 / 0.511 (+0.113 [+0.071, +0.156]), weight there 0.643 / 0.563
  (+0.079 [+0.035, +0.124]); a jumper keeps a child 0.490 / 0.381 (+0.108 [+0.083, +0.132]; a
  stayer 0.711 / 0.715); free jumps 0.038 / 0.098 of P a frame. But it does not buy a better
  estimate: the particles' poses are as good on average (mean_pose 28.07 / 28.29, -0.22
  [-0.45, +0.05]), the nearest particle is further (20.6 / 19.8, +0.83 [+0.73, +0.93]), and the
  weighted mean of the markers, which is the estimate, is worse (mix_pose 23.7 / 21.7, +1.92
  [+1.59, +2.25]): averaging particles from more spaces gains the switching GPDM 6.5 mm on its
  average particle and the graph 4.4. That is the run's pose error (22.8 / 20.6, +2.21 [+1.73,
  +2.70]); the root is even (17.7 / 18.3, -0.57 [-2.61, +1.10]). The graph has no particle in
  the truth's space in 11.0 % of frames (switching 0.5 %).
* **Walking, 1000 particles**: the shares within 0.04 of those at 100 for both methods (ESS
  0.649 / 0.613, truth's space 0.640 / 0.529, weight 0.658 / 0.582, jumper kept 0.457 / 0.373,
  nearest particle 19.5 / 18.7, mean particle 27.97 / 28.00, weighted mean 23.4 / 21.5, +1.93
  [+1.81, +2.05]), pose +1.90 [+1.72, +2.07]. A tenth of the particles does not change how
  either method spends them, and the graph does not gain on the baseline from it.
* **Jogging, 100 particles**: ESS 0.614 / 0.556 / 0.612 (+0.059 [+0.038, +0.078]); jumpers kept
  0.514 / 0.211 (+0.303); but the particles in the truth's space are even (0.234 / 0.237) and the
  graph has none there in 48 % of frames (switching 2 %; the three takes' spaces hold similar
  poses). The graph's lower error (-9.6 [-22.8, +0.9]) is all root (-10.6 [-26.3, +1.9]; pose
  -0.44 [-1.42, +0.50]), i.e. its fewer failed runs (the depth drift); the estimate's pose
  (mix_pose 43.7 / 44.0 / 42.0) and the nearest particle (37.6 / 36.3 / 33.4) do not favour it.
  At 1000 particles the same pattern (ESS +0.045, jumpers kept +0.256, truth's space -0.009,
  none there in 29 % of frames) with an even error (-0.1 [-3.3, +3.1]).
* **Gesture, 250 particles** (``--repeats 1``, 10 runs): the graph leaves its space in 0.3 % of
  particle-frames (switching 9.7 %), has no particle in the truth's space in 48 % of frames
  (switching 1.9 %), and its nearest particle is 103 mm from the truth's pose against 69 (+34.4
  [+18.8, +53.8]); ESS 0.476 / 0.431 / 0.309. Error 239 / 219 / 253 mm.

So the graph does use its particles the way the paper says (more effective particles, its
jumpers more often kept, on walking more particles and weight in the truth's space), at 100
particles as at 1000, but that is not what sets the error here: the baseline's steady uniform
jumps keep particles in every space, whose weighted mean fits the pose better on walking and
whose spread keeps some particle near the kata's poses on gesture. This is
``benchmarks/estimate_spread.py``'s finding at 1000 particles (the averaging gain of the pose,
5.5 against 7.3 mm), and it holds at 100. Main at b910060 re-tracks these runs to the bit
(walking graph, 100 particles, 20 of 20).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from retrack import overrides  # noqa: E402

import gpdmgraph.track.filter as filter_module  # noqa: E402
from gpdmgraph.experiments.statistics import bootstrap_interval  # noqa: E402
from gpdmgraph.experiments.tracking import nearest_training_spaces, recorded_filter  # noqa: E402
from gpdmgraph.graph import dynamics_for  # noqa: E402
from gpdmgraph.graph.io import load_model  # noqa: E402
from gpdmgraph.motion.skeleton import marker_error  # noqa: E402
from gpdmgraph.track.evaluate import evaluate_run  # noqa: E402
from gpdmgraph.track.filter import FilterSettings, ParticleFilter, true_poses  # noqa: E402
from gpdmgraph.vision.bundle import CaptureBundle  # noqa: E402

KEYS = ("error", "root", "pose", "ess", "ancestors", "truth_heads", "truth_weight",
        "truth_empty", "best_pose", "mean_pose", "mix_pose", "leave", "jumper_kept", "stayer_kept")


def track_logged(dynamics, bundle, settings: FilterSettings, seed: int):
    """The run, its frame records, the inter-transitions' (space in, z in, space out, z out,
    at a space's end) and the resamplings' picks, in order."""
    log, picks = [], []
    inner, resample_inner = dynamics.inter_transition, filter_module.systematic_resample

    def recording(space, z, poses, rng):
        out = inner(space, z, poses, rng)
        if dynamics.n_spaces > 1:
            cont = dynamics.continuation
            at_end = cont.end_target[cont.phase(np.asarray(space, dtype=np.int64),
                                                np.asarray(z, dtype=float))] >= 0
        else:
            at_end = np.zeros(len(space), dtype=bool)
        log.append((np.array(space), np.array(z), np.array(out[0]), np.array(out[1]), at_end))
        return out

    def resample(weights, rng):
        idx = resample_inner(weights, rng)
        picks.append(np.array(idx))
        return idx

    dynamics.inter_transition = recording
    filter_module.systematic_resample = resample
    try:
        with ParticleFilter(dynamics, bundle, bundle.camera, settings=settings,
                            rng=np.random.default_rng(seed)) as pf:
            run = pf.run()
            records = list(pf.records)
    finally:
        filter_module.systematic_resample = resample_inner
        del dynamics.inter_transition
    return run, records, log, picks


def measure(dynamics, records, log, picks, truth, frames: range) -> dict[str, float]:
    """The per-frame measures of the module docstring, averaged over ``frames``."""
    spec = dynamics.spec
    near = nearest_training_spaces(dynamics, truth)
    zero = np.zeros((len(truth), 2))
    truth_markers = spec.markers(truth, zero, np.zeros(len(truth)))
    acc: dict[str, list[float]] = {k: [] for k in KEYS[3:]}
    for t in frames:
        r = records[t]
        P = len(r.space)
        acc["ess"].append(r.ess / P)
        if t < len(picks):
            acc["ancestors"].append(len(np.unique(picks[t])) / P)
        here = r.space == near[t]
        acc["truth_heads"].append(here.mean())
        acc["truth_weight"].append(r.weights[here].sum())
        acc["truth_empty"].append(float(not here.any()))
        poses = dynamics.decode(r.space, r.z)
        m = spec.markers(poses, np.zeros((P, 2)), np.zeros(P))
        err = marker_error(m, truth_markers[t][None])
        acc["best_pose"].append(err.min())
        acc["mean_pose"].append(float(r.weights @ err))
        mixed = np.einsum("p,pmc->mc", r.weights, m)
        acc["mix_pose"].append(float(marker_error(mixed[None], truth_markers[t][None])[0]))
        if t < len(log) and t + 1 < len(picks):
            s_in, z_in, s_out, z_out, at_end = log[t]
            moved = (s_out != s_in) | np.any(z_out != z_in, axis=1)
            free = moved & ~at_end
            acc["leave"].append(free.mean())
            children = np.bincount(picks[t + 1], minlength=P) > 0
            if free.any():
                acc["jumper_kept"].append(children[free].mean())
            if (~moved).any():
                acc["stayer_kept"].append(children[~moved].mean())
    return {k: float(np.mean(v)) if v else float("nan") for k, v in acc.items()}


def run_cell(results: Path, protocol: str, method: str, cell: int, repeat: int,
             changes: dict, frames: tuple[int, int] | None) -> dict:
    cells = results / "cells"
    kind = "gpdm" if method == "gpdm" else "graph"
    recorded = recorded_filter(json.loads(
        (cells / f"{protocol}-{method}-s{cell}.json").read_text()))
    settings = replace(FilterSettings(**recorded), **changes)
    model = load_model(cells / f"{protocol}-{kind}-s{cell}.gpdmgraph.npz")
    dynamics = dynamics_for(model, method)
    seed = cell + 1000 * repeat
    with CaptureBundle.open(cells / f"{protocol}-s{cell}-bundle") as bundle:
        truth = true_poses(bundle.truth, model.spec)
        run, records, log, picks = track_logged(dynamics, bundle, settings, seed)
    window = range(len(records)) if frames is None else range(frames[0], frames[1] + 1)
    errors = evaluate_run(run)
    return {"cell": cell, "filter_seed": seed, "method": method,
            "error": errors["mean_error_mm"], "root": errors["root_error_mm"],
            "pose": errors["pose_error_mm"],
            "max_error_mm": max(errors["per_frame_mm"]),
            **measure(dynamics, records, log, picks, truth, window)}


def mean_of(rows: list[dict], method: str, key: str) -> float:
    """Mean of ``key`` over ``method``'s rows, NaNs left out (NaN when none has a value)."""
    values = [r[key] for r in rows
              if r["method"] == method and not np.isnan(r.get(key, np.nan))]
    return float(np.mean(values)) if values else float("nan")


def report(rows: list[dict], methods: list[str], title: str) -> None:
    """The mean over runs per method, then each other method against the first, paired by
    (cell, filter seed): mean difference [95 % bootstrap interval]."""
    print(f"\n{title}; mean over runs")
    print(f"{'measure':<14}" + "".join(f"{m:>11}" for m in methods))
    for k in KEYS:
        print(f"{k:<14}" + "".join(f"{mean_of(rows, m, k):>11.3f}" for m in methods))
    first = {(r["cell"], r["filter_seed"]): r for r in rows if r["method"] == methods[0]}
    for other in methods[1:]:
        theirs = {(r["cell"], r["filter_seed"]): r for r in rows if r["method"] == other}
        keys = sorted(set(first) & set(theirs))
        print(f"\n{methods[0]} - {other}, paired over {len(keys)} runs: mean [95 % interval]")
        for k in KEYS:
            d = np.array([first[c].get(k, np.nan) - theirs[c].get(k, np.nan) for c in keys])
            d = d[~np.isnan(d)]
            if len(d) < 2:
                continue
            low, high = bootstrap_interval(d)
            print(f"  {k:<14}{d.mean():+9.3f} [{low:+.3f}, {high:+.3f}]")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path, help="results folder, or an --out JSON to report")
    parser.add_argument("protocol", nargs="?")
    parser.add_argument("--particles", type=int)
    parser.add_argument("--methods", nargs="+", default=["graph", "switching", "gpdm"],
                        choices=("graph", "switching", "gpdm"))
    parser.add_argument("--cells", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--repeats", type=int, default=1, help="filter seeds per cell")
    parser.add_argument("--frames", type=int, nargs=2, metavar=("A", "B"))
    parser.add_argument("--filter", dest="filter_settings", nargs="*", default=[],
                        metavar="KEY=VALUE", help="more numeric FilterSettings fields to replace")
    parser.add_argument("--out", type=Path, help="write the rows here (JSON)")
    args = parser.parse_args()
    if args.results.suffix == ".json":
        saved = json.loads(args.results.read_text())
        methods = [m for m in args.methods if any(r["method"] == m for r in saved["rows"])]
        report(saved["rows"], methods, f"{saved['protocol']}, P = {saved['particles']}, "
               f"{args.results.name}")
        return
    if args.protocol is None or args.particles is None:
        parser.error("tracking needs PROTOCOL and --particles")
    changes = {**overrides(args.filter_settings, FilterSettings, "--filter"),
               "particles": args.particles}
    rows = []
    for cell in args.cells:
        for repeat in range(args.repeats):
            for method in args.methods:
                row = run_cell(args.results, args.protocol, method, cell, repeat, changes,
                               args.frames)
                rows.append(row)
                print(f"{args.protocol} P={args.particles} cell {cell} seed {row['filter_seed']} "
                      f"{method}: " + ", ".join(f"{k} {row[k]:.3g}" for k in KEYS), flush=True)
    window = "all frames" if args.frames is None else f"frames {args.frames[0]}-{args.frames[1]}"
    if args.out is not None:
        args.out.write_text(json.dumps({"protocol": args.protocol, "particles": args.particles,
                                        "frames": args.frames, "rows": rows}))
    report(rows, args.methods, f"{args.protocol}, P = {args.particles}, cells {args.cells} x "
           f"{args.repeats}, {window}")


if __name__ == "__main__":
    main()
