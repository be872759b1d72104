"""Where a graph sends the particles that reach the end of its training take, on an experiment's
cell: the end's target, the best continuation in every space, and the run's jumps out of the
end's space frame by frame, beside the space of the training pose nearest the truth.

Run: ``python benchmarks/take_end.py RESULTS PROTOCOL SEED`` with ``RESULTS`` the folder of a
``gpdmgraph experiment tracking --out RESULTS`` run (it reads the cell's saved graph and its
graph run). Made to see why on gesture v2, whose test starts where the training take ends, the
graph's particles leave for one space while the truth's nearest poses lie in others.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from gpdmgraph.experiments.tracking import nearest_training_spaces
from gpdmgraph.graph.io import load_model
from gpdmgraph.track.filter import true_poses
from gpdmgraph.track.run import TrackingRun
from gpdmgraph.vision.bundle import CaptureBundle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("protocol")
    parser.add_argument("seed", type=int)
    parser.add_argument("--every", type=int, default=5, help="print every N-th frame")
    args = parser.parse_args()
    cells = args.results / "cells"
    model = load_model(cells / f"{args.protocol}-graph-s{args.seed}.gpdmgraph.npz")
    run = TrackingRun.load(cells / f"{args.protocol}-graph-s{args.seed}.run.npz")
    cont = model.continuation
    tl = cont.timeline
    for end in np.flatnonzero(tl.next < 0):
        target = int(cont.end_target[end])
        costs = cont.best_in_space_cost[end]
        print(f"take end: space {tl.space[end]} frame {tl.time[end]} -> space {tl.space[target]} "
              f"frame {tl.time[target]} (match cost {cont.cost[end, target]:.3f}; the jump "
              f"threshold of candidates is {model.settings.jump_threshold})")
        print("  best continuation in each space (match cost): "
              + ", ".join(f"{k}: {c:.3f}" for k, c in enumerate(costs)))
    with CaptureBundle.open(cells / f"{args.protocol}-s{args.seed}-bundle") as bundle:
        poses = true_poses(bundle.truth, model.spec)
    nearest = nearest_training_spaces(model, poses)
    space, jumps = run["particles_space"], run["jumps"]
    k_end = int(tl.space[np.flatnonzero(tl.next < 0)[0]])
    print(f"\nframe  particles in space {k_end}  jumps out of it (to space: count)  "
          f"space of the nearest training pose")
    for t in range(0, len(space), args.every):
        out = {int(b): int(jumps[t, k_end, b]) for b in np.flatnonzero(jumps[t, k_end])}
        print(f"{t:5d}  {int((space[t] == k_end).sum()):5d}  {out}  {int(nearest[t])}")


if __name__ == "__main__":
    main()
