"""Where can the graph's state-dependent jumps go? Its exits against the truth's path, per cell.

Run: ``python benchmarks/jump_reach.py RESULTS PROTOCOL [--seeds 0 1 2]`` with ``RESULTS`` the
folder of a ``gpdmgraph experiment tracking --out RESULTS`` run (it reads each cell's saved graph
and test render's true poses; a few seconds a cell). Made to see why on gesture the graph's
particles do not follow the truth's nearest training spaces (10 -> 9 -> 5 -> 1 in cell 0) while
the switching GPDM's do. For each cell it prints:

* the share of in-space frames (not a space's last) from which *any* frame of another space
  matches below the candidates' ``jump_threshold`` (the windowed match cost of
  ``gpdmgraph.graph.continuation``), and from which a *candidate's exit* does (what the graph
  can take), with the mean per-frame leaving probability (the switching GPDM's: 0.1);
* the median best match cost to another space (how alike this motion's spaces are);
* the truth's path through the spaces of its nearest training poses (Eq. 8, frame by frame) and,
  for each step a -> b of it, the best match from a frame of a to a target in b, by any target
  and by a candidate's exit: a step whose best match is above the threshold cannot be taken by
  any rule that jumps between similar poses (Eq. 7), only by a state-independent jump.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from gpdmgraph.experiments.tracking import nearest_training_spaces
from gpdmgraph.graph.io import load_model
from gpdmgraph.track.filter import true_poses
from gpdmgraph.vision.bundle import CaptureBundle


def space_pairs(model) -> tuple[np.ndarray, np.ndarray]:
    """(K, K) best match cost from an in-space frame of a to a target of b: by any target, and
    by a candidate's exit (inf where none)."""
    cont, tl = model.continuation, model.continuation.timeline
    costs = model._exits[1]
    K = model.n_spaces
    any_, cand = np.full((K, K), np.inf), np.full((K, K), np.inf)
    inside = cont.end_target < 0
    for a in range(K):
        rows = np.flatnonzero((tl.space == a) & inside)
        if not len(rows):
            continue
        any_[a] = cont.best_in_space_cost[rows].min(axis=0)
        for b in np.unique(model.candidates.space):
            cols = np.flatnonzero(model.candidates.space == b)
            cand[a, b] = costs[np.ix_(rows, cols)].min()
        any_[a, a] = cand[a, a] = np.inf
    return any_, cand


def cell(results: Path, protocol: str, seed: int) -> None:
    cells = results / "cells"
    model = load_model(cells / f"{protocol}-graph-s{seed}.gpdmgraph.npz")
    s, cont = model.settings, model.continuation
    tl = cont.timeline
    inside = cont.end_target < 0
    other = cont.best_in_space_cost.copy()
    other[np.arange(len(other)), tl.space] = np.inf
    best_other = other[inside].min(axis=1)
    exit_cost = model._exits[1][inside]
    p = np.where(exit_cost < s.jump_threshold,
                 s.jump_rate * np.exp(-exit_cost / s.jump_scale), 0.0).max(axis=1, initial=0.0)
    print(f"{protocol} cell {seed}: {model.n_spaces} spaces, {len(model.candidates)} candidates; "
          f"in-space frames with another space below the threshold {s.jump_threshold:g}: "
          f"any target {np.mean(best_other < s.jump_threshold):.2f}, a candidate's exit "
          f"{np.mean(p > 0):.2f}; mean leaving probability {p.mean():.3f}; median best match "
          f"to another space {np.median(best_other):.3f}")
    with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle:
        poses = true_poses(bundle.truth, model.spec)
    near = nearest_training_spaces(model, poses)
    steps = [(int(a), int(b)) for a, b in zip(near[:-1], near[1:], strict=True) if a != b]
    path = [int(near[0])] + [b for _, b in steps]
    any_, cand = space_pairs(model)
    print(f"  truth's nearest spaces: {' -> '.join(map(str, path))}")
    seen: list[tuple[int, int]] = []
    for a, b in steps:
        if (a, b) not in seen:
            seen.append((a, b))
    above = sum(any_[a, b] >= s.jump_threshold for a, b in seen)
    print("  its steps (best match any target / by a candidate's exit): "
          + ", ".join(f"{a}->{b} {any_[a, b]:.3f} / {cand[a, b]:.3f}" for a, b in seen)
          + f"; {above} of {len(seen)} above the threshold by any target")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("protocol")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    for seed in args.seeds:
        cell(args.results, args.protocol, seed)


if __name__ == "__main__":
    main()
