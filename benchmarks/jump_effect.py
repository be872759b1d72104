"""What a jump does, measured on an experiment's saved cells: when particles leave, where to, and
how the jumpers fare against the particles that stayed, one frame and a few frames later.

Run: ``python benchmarks/jump_effect.py RESULTS PROTOCOL --methods graph switching --seeds 0 1 2
[--set KEY=VALUE ...]`` with ``RESULTS`` the folder of a ``gpdmgraph experiment tracking --out
RESULTS`` run (each cell's saved graph and render, filter seed = cell, 1000 particles, the
experiment's filter settings). It tracks each cell and records every inter-transition and every
resampling, then prints per method, over the cells:

* ``free_per_frame`` / ``link_per_frame``: particles leaving a space by a jump (candidate exit,
  switch) and by a space's last frame (link, a take's end), per frame;
* ``free_burst``: the per-frame count's coefficient of variation (0: the same count every
  frame); ``frames_no_jump``: the share of frames without a free jump;
* ``leave_share``: free jumps over the particles not at a space's end;
* ``exit_open``: the share of those particles with a nonzero leaving probability;
* ``spaces_eff``: the effective number of spaces the particles are in (exp of the entropy of
  their shares), mean over frames;
* ``fitness_1``: the jumpers' share of the next frame's weight over their share of the
  particles (1: a jump is as good as staying; above 1 the likelihood prefers the jumpers);
* ``offspring_5`` / ``offspring_10``: the share of particles 5 / 10 resamplings later that
  descend from this frame's jumpers, over the jumpers' share (1: neutral);
* ``pose_mm_jump`` / ``pose_mm_stay``: the decoded pose's 15-marker error (both at one root,
  mm) to the truth at the next frame, mean over jumpers and over stayers;
* ``to_truth_space``: the share of jumps that land in the space of the truth's nearest
  training pose (next frame), ``stay_in_truth_space`` the stayers' share already there;
* ``error_mm``: the runs' mean 15-marker error.

On the fixture of 2026-12-21 (/work/t1/results, cells 0-2, graph / switching): walking jumps
40 / 98 a frame, the graph's count varying by 98 % from frame to frame (16 % of frames without a
jump) against 6 %; the jumpers' fitness 0.43 / 0.27, offspring after 10 resamplings 0.56 /
0.33; the particles in 1.7 / 2.5 effective spaces, the stayers' pose 28.8 / 28.0 mm. Gesture:
2.9 / 96 jumps a frame (an exit open for 6 % of the graph's particles), fitness 0.47 / 0.11,
1.3 / 2.3 effective spaces, 20 % / 64 % of the stayers in the truth's nearest space and their
pose 152 / 92 mm: the graph's jumps are the better ones, but its particles stay in the wrong
spaces. Jogging (cell 0): fitness 0.45 / 0.15.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

import gpdmgraph.track.filter as filter_module
from gpdmgraph.experiments.tracking import nearest_training_spaces
from gpdmgraph.graph import dynamics_for
from gpdmgraph.graph.io import load_model
from gpdmgraph.graph.spaces import TransitionSettings
from gpdmgraph.motion.skeleton import marker_error
from gpdmgraph.track.evaluate import evaluate_run
from gpdmgraph.track.filter import ParticleFilter, true_poses
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.bundle import CaptureBundle

sys_resample = filter_module.systematic_resample
HORIZONS = (5, 10)


def overrides(pairs: list[str]) -> dict:
    known = {f: type(getattr(TransitionSettings(), f))
             for f in TransitionSettings.__dataclass_fields__}
    out = {}
    for pair in pairs:
        key, _, value = pair.partition("=")
        out[key] = known[key](value) if known[key] is not bool else value.lower() in ("1", "true")
    return out


def track_recorded(dynamics, bundle, seed: int):
    """Track with the filter's settings of the experiment; returns the run, per-frame jump logs
    (space in, z in, space out, z out, at a space's end, leaving probability) and resampling
    indices."""
    log, picks = [], []
    inner = dynamics.inter_transition

    def recording(space, z, poses, rng):
        out = inner(space, z, poses, rng)
        cont = dynamics.continuation
        g = cont.phase(np.asarray(space, dtype=np.int64), np.asarray(z, dtype=float))
        log.append((np.array(space), np.array(z), np.array(out[0]), np.array(out[1]),
                    cont.end_target[g] >= 0, dynamics.jump_probability(space, z)))
        return out

    def resample(weights, rng):
        idx = sys_resample(weights, rng)
        picks.append(np.array(idx))
        return idx

    dynamics.inter_transition = recording
    filter_module.systematic_resample = resample
    try:
        with ParticleFilter(dynamics, bundle, bundle.camera,
                            settings=FilterSettings(particles=1000),
                            rng=np.random.default_rng(seed)) as pf:
            run = pf.run()
            records = list(pf.records)
    finally:
        filter_module.systematic_resample = sys_resample
        del dynamics.inter_transition
    return run, records, log, picks


def measure(dynamics, records, log, picks, truth) -> dict[str, float]:
    """The measures of the module docstring for one run."""
    spec = dynamics.spec
    near = nearest_training_spaces(dynamics, truth)
    truth_markers = spec.markers(truth, np.zeros((len(truth), 2)), np.zeros(len(truth)))
    T = len(records)
    acc: dict[str, list[float]] = {k: [] for k in (
        "free", "link", "inside", "open", "fit_num", "fit_den", "pose_jump", "pose_stay",
        "to_truth", "stay_truth")}
    off = {h: [0.0, 0.0] for h in HORIZONS}
    for t in range(min(len(log), T - 1)):
        s_in, z_in, s_out, z_out, at_end, p = log[t]
        moved = (s_out != s_in) | np.any(z_out != z_in, axis=1)
        free, link = moved & ~at_end, moved & at_end
        acc["free"].append(free.sum())
        acc["link"].append(link.sum())
        acc["inside"].append((~at_end).sum())
        acc["open"].append(((p > 0) & ~at_end).sum())
        nxt = records[t + 1]
        if free.any() and (~moved).any():
            w = nxt.weights
            acc["fit_num"].append(w[free].sum())
            acc["fit_den"].append(free.mean())
            poses = dynamics.decode(nxt.space, nxt.z)
            m = spec.markers(poses, np.zeros((len(poses), 2)), np.zeros(len(poses)))
            err = marker_error(m, truth_markers[t + 1][None])
            acc["pose_jump"].extend(err[free])
            acc["pose_stay"].append(err[~moved].mean())
            acc["to_truth"].extend(nxt.space[free] == near[t + 1])
            acc["stay_truth"].append(np.mean(nxt.space[~moved] == near[t + 1]))
            # picks[t + 1] is the resampling of frame t + 1 (picks[0] is frame 0's).
            tag = free.astype(float)
            for h in range(1, max(HORIZONS) + 1):
                if t + h >= len(picks):
                    break
                tag = tag[picks[t + h]]
                if h in off:
                    off[h][0] += tag.mean()
                    off[h][1] += free.mean()
    K = dynamics.n_spaces
    eff = []
    for r in records:
        share = np.bincount(r.space, minlength=K) / len(r.space)
        share = share[share > 0]
        eff.append(float(np.exp(-(share * np.log(share)).sum())))
    inside = max(1.0, float(np.sum(acc["inside"])))
    out = {
        "free_per_frame": float(np.mean(acc["free"])),
        "free_burst": float(np.std(acc["free"]) / max(1e-12, np.mean(acc["free"]))),
        "frames_no_jump": float(np.mean(np.asarray(acc["free"]) == 0)),
        "link_per_frame": float(np.mean(acc["link"])),
        "leave_share": float(np.sum(acc["free"]) / inside),
        "exit_open": float(np.sum(acc["open"]) / inside),
        "spaces_eff": float(np.mean(eff)),
        "fitness_1": float(np.sum(acc["fit_num"]) / max(1e-12, np.sum(acc["fit_den"]))),
        "pose_mm_jump": float(np.mean(acc["pose_jump"])) if acc["pose_jump"] else np.nan,
        "pose_mm_stay": float(np.mean(acc["pose_stay"])) if acc["pose_stay"] else np.nan,
        "to_truth_space": float(np.mean(acc["to_truth"])) if acc["to_truth"] else np.nan,
        "stay_in_truth_space": float(np.mean(acc["stay_truth"])) if acc["stay_truth"] else np.nan,
    }
    for h in HORIZONS:
        out[f"offspring_{h}"] = off[h][0] / off[h][1] if off[h][1] else np.nan
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("protocol")
    parser.add_argument("--methods", nargs="+", default=["graph", "switching"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--set", dest="settings", nargs="*", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    changes = overrides(args.settings)
    cells = args.results / "cells"
    table: dict[str, list[dict]] = {m: [] for m in args.methods}
    for seed in args.seeds:
        for method in args.methods:
            model = load_model(cells / f"{args.protocol}-graph-s{seed}.gpdmgraph.npz")
            model.settings = replace(model.settings, **changes)
            dynamics = dynamics_for(model, method)
            with CaptureBundle.open(cells / f"{args.protocol}-s{seed}-bundle") as bundle:
                truth = true_poses(bundle.truth, model.spec)
                run, records, log, picks = track_recorded(dynamics, bundle, seed)
            row = measure(dynamics, records, log, picks, truth)
            row["error_mm"] = evaluate_run(run)["mean_error_mm"]
            table[method].append(row)
            print(f"{args.protocol} cell {seed} {method}: " + ", ".join(
                f"{k} {v:.3g}" for k, v in row.items()), flush=True)
    keys = list(next(iter(table.values()))[0])
    print(f"\n{args.protocol}, cells {args.seeds}, {changes or 'saved settings'}; mean over cells")
    print(f"{'measure':<22}" + "".join(f"{m:>12}" for m in args.methods))
    for k in keys:
        print(f"{k:<22}" + "".join(f"{np.nanmean([r[k] for r in table[m]]):>12.4g}"
                                   for m in args.methods))


if __name__ == "__main__":
    main()
