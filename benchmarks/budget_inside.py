"""Inside the filter at a small particle budget: does the graph spend its particles better (#12)?

    python benchmarks/budget_inside.py RESULTS PROTOCOL --particles 100
        [--methods graph switching gpdm] [--cells 0 1 ...] [--repeats 1] [--frames A B]
        [--out FILE.json]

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
* ``best_pose`` / ``mean_pose``: the nearest particle's and the weighted mean particle's
  decoded pose error to the truth (markers at one root, mm): is any particle near the truth;
* ``leave``: free jumps (not a space's last frame) per frame over P;
* ``jumper_kept`` / ``stayer_kept``: the share of this frame's free jumpers, and of the
  particles that did not move, that have at least one child at the next resampling.

Then the mean over runs per method.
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
from gpdmgraph.experiments.tracking import nearest_training_spaces, recorded_filter  # noqa: E402
from gpdmgraph.graph import dynamics_for  # noqa: E402
from gpdmgraph.graph.io import load_model  # noqa: E402
from gpdmgraph.motion.skeleton import marker_error  # noqa: E402
from gpdmgraph.track.evaluate import evaluate_run  # noqa: E402
from gpdmgraph.track.filter import FilterSettings, ParticleFilter, true_poses  # noqa: E402
from gpdmgraph.vision.bundle import CaptureBundle  # noqa: E402

KEYS = ("error", "root", "pose", "ess", "ancestors", "truth_heads", "truth_weight",
        "truth_empty", "best_pose", "mean_pose", "leave", "jumper_kept", "stayer_kept")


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
    values = [r[key] for r in rows if r["method"] == method and not np.isnan(r[key])]
    return float(np.mean(values)) if values else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("protocol")
    parser.add_argument("--particles", type=int, required=True)
    parser.add_argument("--methods", nargs="+", default=["graph", "switching", "gpdm"],
                        choices=("graph", "switching", "gpdm"))
    parser.add_argument("--cells", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--repeats", type=int, default=1, help="filter seeds per cell")
    parser.add_argument("--frames", type=int, nargs=2, metavar=("A", "B"))
    parser.add_argument("--filter", dest="filter_settings", nargs="*", default=[],
                        metavar="KEY=VALUE", help="more numeric FilterSettings fields to replace")
    parser.add_argument("--out", type=Path, help="write the rows here (JSON)")
    args = parser.parse_args()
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
    print(f"\n{args.protocol}, P = {args.particles}, cells {args.cells} x {args.repeats}, "
          f"{window}; mean over runs")
    print(f"{'measure':<14}" + "".join(f"{m:>11}" for m in args.methods))
    for k in KEYS:
        print(f"{k:<14}" + "".join(f"{mean_of(rows, m, k):>11.3f}" for m in args.methods))
    if args.out is not None:
        args.out.write_text(json.dumps({"protocol": args.protocol, "particles": args.particles,
                                        "frames": args.frames, "rows": rows}))


if __name__ == "__main__":
    main()
