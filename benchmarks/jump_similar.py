"""Is it the jumps to unlike spaces that give the switching GPDM its lead? The switching GPDM
with its destinations cut to the spaces whose best continuation matches below a threshold, on
an experiment's saved cells, paired as ``benchmarks/retrack.py``.

Run: ``python benchmarks/jump_similar.py RESULTS PROTOCOL --seeds 0 1 ... [--repeats R]
--below C [--out FILE.json] [--against OTHER.json]``. The switching GPDM's rate (0.1 a frame)
and landing stay; a particle switches only to a space whose best target for its phase costs
less than ``C`` (the graph's ``jump_threshold`` is 0.1), chosen uniformly among those, and stays
where there is none. ``--against`` the plain switching GPDM's runs says what the jumps to
unlike spaces were worth.

On the fixture of 2026-12-21 (/work/t1/results, below 0.1, cut - plain switching): walking
+0.6 mm [-0.3, +1.5] (10 cells x 2; still -0.8 [-1.6, -0.2] against the graph), gesture
+60.8 [+25.3, +104.3] (cells 0-3 x 5; 214.5 mm against 153.7, the graph 202.4): the switching
GPDM's lead on the kata is its jumps to unlike spaces, on walking its steady rate.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from retrack import paired, track_cell  # noqa: E402

from gpdmgraph.experiments.tracking import FAILURE_MM  # noqa: E402
from gpdmgraph.graph import dynamics_for  # noqa: E402
from gpdmgraph.graph.io import load_model  # noqa: E402
from gpdmgraph.track.settings import FilterSettings  # noqa: E402


def similar_only(dynamics, below: float) -> None:
    """Cut the switching model's open spaces to those matching below ``below``."""
    cont = dynamics.continuation
    inner = cont.open_spaces

    def open_spaces(phase, space):
        return inner(phase, space) & (cont.best_in_space_cost[phase] < below)

    cont.open_spaces = open_spaces


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("protocol")
    parser.add_argument("--seeds", type=int, nargs="+", required=True)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--below", type=float, required=True)
    parser.add_argument("--out", type=Path)
    parser.add_argument("--against", type=Path)
    args = parser.parse_args()
    cells = args.results / "cells"
    rows = []
    for seed in args.seeds:
        model = load_model(cells / f"{args.protocol}-graph-s{seed}.gpdmgraph.npz")
        dynamics = dynamics_for(model, "switching")
        similar_only(dynamics, args.below)
        for repeat in range(args.repeats):
            row = track_cell(cells, args.protocol, seed, repeat, dynamics,
                             FilterSettings(particles=1000))
            filter_seed = row["filter_seed"]
            rows.append(row)
            print(f"{args.protocol} switching below {args.below:g} cell {seed} filter seed "
                  f"{filter_seed}: {row['mean_error_mm']:.1f} mm (largest frame "
                  f"{row['max_error_mm']:.0f})", flush=True)
    means = np.array([r["mean_error_mm"] for r in rows])
    failed = sum(r["max_error_mm"] > FAILURE_MM for r in rows)
    print(f"{args.protocol} switching to spaces below {args.below:g}: mean {means.mean():.1f} "
          f"mm, median {np.median(means):.1f}, failed {failed}/{len(rows)}")
    if args.against is not None:
        print(paired(rows, json.loads(args.against.read_text())["runs"]))
    if args.out is not None:
        args.out.write_text(json.dumps({"protocol": args.protocol, "method": "switching",
                                        "below": args.below, "runs": rows}))


if __name__ == "__main__":
    main()
