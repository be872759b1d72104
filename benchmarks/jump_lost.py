"""Would the graph gain from leaving its space while the likelihood says the body is lost? A
prototype on an experiment's saved cells, paired as ``benchmarks/retrack.py``.

Run: ``python benchmarks/jump_lost.py RESULTS PROTOCOL METHOD --seeds 0 1 ... [--repeats R]
--floor F [--set KEY=VALUE ...] [--out FILE.json] [--against OTHER.json]``. Each frame, before
the inter-transition, the model's floor (graph: ``jump_floor``, a uniform jump as the switching
GPDM's; switching: ``switch_probability``) is set to ``F`` times how lost the filter finds the
body: its adaptive relocation share over its largest (``FilterSettings.relocate_adaptive``:
0 while the particles' mean likelihood keeps its recent level, up to 1 when it falls by 2 or
more log units), so the model explores only while its particles do not explain the image. The
filter has no hook for this: the benchmark reads the filter's share; a model setting would need
one line in ``ParticleFilter._inter_transition`` to pass it. Prints the runs as retrack.py does.

On the fixture of 2026-12-21 (/work/t1/results; gated - plain graph, paired): walking is never
found lost (0 % of frames; runs identical); gesture (cells 0-3 x 5 filter seeds, lost in 33-38 %
of frames) floor 0.1 -17.0 mm [-56.6, +27.3], 0.3 -35.2 [-62.3, -8.4] (167.2 mm; against the
switching GPDM +13.5 [-8.1, +40.2], its lead was 48.8); jogging (10 cells x 2, lost in 8 %)
0.1 +1.9 [-1.1, +5.4] (failed runs 2 -> 4 of 20), 0.3 +3.3 [-0.0, +6.9] (2 -> 7). Exploring
while lost helps the kata and costs the jog, so it did not become a setting.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from retrack import overrides, paired  # noqa: E402

from gpdmgraph.experiments.tracking import FAILURE_MM  # noqa: E402
from gpdmgraph.graph import dynamics_for  # noqa: E402
from gpdmgraph.graph.io import load_model  # noqa: E402
from gpdmgraph.graph.spaces import TransitionSettings  # noqa: E402
from gpdmgraph.track.evaluate import evaluate_run  # noqa: E402
from gpdmgraph.track.filter import ParticleFilter  # noqa: E402
from gpdmgraph.track.settings import FilterSettings  # noqa: E402
from gpdmgraph.vision.bundle import CaptureBundle  # noqa: E402


def lost_gated(pf: ParticleFilter, dynamics, floor: float, method: str):
    """Wrap ``dynamics.inter_transition`` so that its floor follows the filter's lostness;
    returns the per-frame lostness it uses and a function that undoes the wrapping."""
    inner, base, seen = dynamics.inter_transition, dynamics.settings, []
    key = "jump_floor" if method == "graph" else "switch_probability"

    def gated(space, z, poses, rng):
        largest = pf.settings.relocate_share
        lost = float(pf._relocate_now) / largest if largest > 0 else 0.0
        seen.append(lost)
        dynamics.settings = replace(base, **{key: floor * lost})
        return inner(space, z, poses, rng)

    def restore() -> None:
        del dynamics.inter_transition
        dynamics.settings = base

    dynamics.inter_transition = gated
    return seen, restore


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("protocol")
    parser.add_argument("method", choices=("graph", "switching"))
    parser.add_argument("--seeds", type=int, nargs="+", required=True)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--floor", type=float, required=True)
    parser.add_argument("--set", dest="settings", nargs="*", default=[], metavar="KEY=VALUE")
    parser.add_argument("--out", type=Path)
    parser.add_argument("--against", type=Path)
    args = parser.parse_args()
    changes = overrides(args.settings, TransitionSettings, "--set")
    cells = args.results / "cells"
    rows, lost_frames = [], []
    for seed in args.seeds:
        model = load_model(cells / f"{args.protocol}-graph-s{seed}.gpdmgraph.npz")
        model.settings = replace(model.settings, **changes)
        for repeat in range(args.repeats):
            dynamics = dynamics_for(model, args.method)
            filter_seed = seed + 1000 * repeat
            with CaptureBundle.open(cells / f"{args.protocol}-s{seed}-bundle") as bundle, \
                    ParticleFilter(dynamics, bundle, bundle.camera,
                                   settings=FilterSettings(particles=1000),
                                   rng=np.random.default_rng(filter_seed)) as pf:
                seen, restore = lost_gated(pf, dynamics, args.floor, args.method)
                try:
                    errors = evaluate_run(pf.run())
                finally:
                    restore()
            lost_frames.append(np.mean(np.asarray(seen) > 0))
            row = {"cell": seed, "filter_seed": filter_seed,
                   **{k: errors[k] for k in ("mean_error_mm", "root_error_mm", "pose_error_mm")},
                   "max_error_mm": max(errors["per_frame_mm"]),
                   "lost_frames": float(lost_frames[-1])}
            rows.append(row)
            print(f"{args.protocol} {args.method} cell {seed} filter seed {filter_seed}: "
                  f"{row['mean_error_mm']:.1f} mm (root {row['root_error_mm']:.1f}, pose "
                  f"{row['pose_error_mm']:.1f}, largest frame {row['max_error_mm']:.0f}; "
                  f"lost in {row['lost_frames']:.0%} of frames)", flush=True)
    means = np.array([r["mean_error_mm"] for r in rows])
    failed = sum(r["max_error_mm"] > FAILURE_MM for r in rows)
    print(f"{args.protocol} {args.method} lost-gated floor {args.floor:g} {changes or ''}: mean "
          f"{means.mean():.1f} mm, median {np.median(means):.1f}, failed {failed}/{len(rows)}, "
          f"frames lost {np.mean(lost_frames):.0%}")
    if args.against is not None:
        print(paired(rows, json.loads(args.against.read_text())["runs"]))
    if args.out is not None:
        args.out.write_text(json.dumps({"protocol": args.protocol, "method": args.method,
                                        "set": changes, "floor": args.floor, "runs": rows}))


if __name__ == "__main__":
    main()
