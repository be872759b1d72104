"""How much a method's estimate gains from averaging its particles, against the particles' own
errors (#12: why the switching GPDM beats the graph on walking with the graph's weight nearer
the truth's take).

    python benchmarks/estimate_spread.py RESULTS [--protocol walking] [--cells 0 1 ...]
        [--methods graph switching gpdm] [--set KEY=VALUE ...] [--filter KEY=VALUE ...]

``RESULTS`` is a ``gpdmgraph experiment tracking --out RESULTS`` folder. Each cell's render is
tracked again with its saved model and the filter the experiment recorded (its own filter seed,
so the run is the saved one to the bit), stage by stage; ``--set`` and ``--filter`` change
``TransitionSettings`` and ``FilterSettings`` fields as in ``benchmarks/retrack.py``. At each
frame's likelihood stage, with the particles' markers M_p and normalised weights w_p, printed as
means over frames and cells (mm; "pose" is the markers relative to the pelvis, "root" the
pelvis on the ground):

* ``estimate``: the error of the weighted mean of the markers (the run's estimate);
* ``particles``: the weighted mean of the particles' own errors, sum_p w_p err(M_p);
* ``gain``: particles - estimate, what averaging the particles buys;
* ``best``: the error of the heaviest particle;
* ``ess``: the effective sample size 1 / sum w_p^2.

Measured on 2026-12-22 on the README's Table 3 cells (``python benchmarks/estimate_spread.py
RESULTS --protocol P``, 10 cells, each run equal to the saved one: the estimate column is
Table 3's mean):

    walking   estimate particles  gain  best  estimate_pose particles_pose gain_pose  ess
    graph         26.1      45.4  19.3  33.9           22.1           27.6       5.5  649
    switching     24.4      45.6  21.3  34.0           20.2           27.6       7.3  613
    gpdm          31.7      52.6  20.9  42.4           24.3           32.0       7.7  571
    jogging
    graph         49.7      70.4  20.7  60.7           39.0           46.1       7.2  617
    switching     51.4      73.5  22.1  61.4           38.6           46.9       8.3  570
    gpdm          51.4      72.8  21.3  60.7           36.5           45.0       8.5  622
    gesture
    graph        193.8     206.6  12.8 199.5          139.5          146.4       7.0  478
    switching    167.3     182.0  14.7 180.6          115.0          122.3       7.3  476
    gpdm         140.9     159.7  18.8 146.6           99.8          113.0      13.2  346

On walking the graph's particles are as good as the switching GPDM's one by one (45.4 against
45.6 mm, the heaviest 33.9 against 34.0, the pose 27.6 against 27.6): its whole 1.7 mm deficit
is the averaging, 19.3 against 21.3 mm (pose 5.5 against 7.3). On jogging its particles are
better (70.4 against 73.5, root 47.3 against 50.5); on gesture they are worse (206.6 against
182.0). Whatever keeps other spaces' particles alive raises the gain (walking, same cells):

    walking                    estimate particles  gain  best  gain_pose  ess
    graph --set jump_floor=0.1     24.6      45.6  21.0  34.1        7.2  619
    graph, mixture 0.02 0.05       24.4      46.0  21.6  34.8        7.4  625
    switching, mixture 0.02 0.05   23.6      46.5  22.9  35.0        8.5  596

(``--filter mixture_resampling=1 mixture_floor=0.02 mixture_switch=0.05``.)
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

from gpdmgraph.experiments.tracking import recorded_filter  # noqa: E402
from gpdmgraph.graph import dynamics_for  # noqa: E402
from gpdmgraph.graph.io import load_model  # noqa: E402
from gpdmgraph.graph.spaces import TransitionSettings  # noqa: E402
from gpdmgraph.track.filter import ParticleFilter  # noqa: E402
from gpdmgraph.track.settings import FilterSettings  # noqa: E402
from gpdmgraph.vision.bundle import CaptureBundle  # noqa: E402

COLUMNS = ("estimate", "particles", "gain", "best", "estimate_pose", "particles_pose",
           "gain_pose", "estimate_root", "particles_root", "ess")


def frame_errors(markers: np.ndarray, weights: np.ndarray, truth: np.ndarray) -> dict:
    """The columns for one frame: particles' markers (P, 15, 3), weights (P,), truth (15, 3)."""
    def err(m: np.ndarray, t: np.ndarray) -> np.ndarray:
        return np.linalg.norm(m - t, axis=-1).mean(axis=-1)

    estimate = np.tensordot(weights, markers, axes=1)
    own = err(markers, truth)
    rel, rel_truth = markers - markers[:, :1], truth - truth[:1]
    rel_estimate = estimate - estimate[:1]
    own_pose = err(rel, rel_truth)
    root = np.linalg.norm((markers[:, 0] - truth[0])[:, [0, 2]], axis=-1)
    row = {"estimate": float(err(estimate, truth)), "particles": float(weights @ own),
           "best": float(own[np.argmax(weights)]),
           "estimate_pose": float(err(rel_estimate, rel_truth)),
           "particles_pose": float(weights @ own_pose),
           "estimate_root": float(np.linalg.norm((estimate[0] - truth[0])[[0, 2]])),
           "particles_root": float(weights @ root), "ess": float(1.0 / np.sum(weights ** 2))}
    row["gain"] = row["particles"] - row["estimate"]
    row["gain_pose"] = row["particles_pose"] - row["estimate_pose"]
    return row


def track_cell(cells: Path, protocol: str, method: str, seed: int, changes: dict,
               filter_changes: dict) -> dict:
    """Means over one cell's frames of the columns, tracking as the experiment did (with the
    transition and filter settings changed by ``changes`` and ``filter_changes``)."""
    recorded = recorded_filter(json.loads((cells / f"{protocol}-{method}-s{seed}.json")
                                          .read_text()))
    kind = "gpdm" if method == "gpdm" else "graph"
    model = load_model(cells / f"{protocol}-{kind}-s{seed}.gpdmgraph.npz")
    model.settings = replace(model.settings, **changes)
    settings = replace(FilterSettings(**recorded), **filter_changes)
    rows = []
    with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle, \
            ParticleFilter(dynamics_for(model, method), bundle, bundle.camera,
                           settings=settings, rng=np.random.default_rng(seed)) as pf:
        while not pf.done:
            result = pf.step_stage()
            if result.stage == "likelihood":
                st = result.state
                rows.append(frame_errors(st.markers, st.weights,
                                         pf.truth_markers[result.frame]))
    return {k: float(np.mean([r[k] for r in rows])) for k in COLUMNS}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--protocol", default="walking")
    parser.add_argument("--cells", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--methods", nargs="+", default=["graph", "switching", "gpdm"],
                        choices=("graph", "switching", "gpdm"))
    parser.add_argument("--set", dest="settings", nargs="*", default=[], metavar="KEY=VALUE",
                        help="TransitionSettings fields to replace")
    parser.add_argument("--filter", dest="filter_settings", nargs="*", default=[],
                        metavar="KEY=VALUE", help="numeric FilterSettings fields to replace")
    args = parser.parse_args()
    changes = overrides(args.settings, TransitionSettings, "--set")
    filter_changes = overrides(args.filter_settings, FilterSettings, "--filter")
    cells = args.results / "cells"
    what = {**changes, **filter_changes} or "saved settings"
    print(f"{args.protocol}, cells {args.cells}, {what}: means over frames and cells, mm")
    print(f"{'method':10s}" + "".join(f"{c:>15s}" for c in COLUMNS))
    for method in args.methods:
        per_cell = [track_cell(cells, args.protocol, method, s, changes, filter_changes)
                    for s in args.cells]
        print(f"{method:10s}" + "".join(
            f"{np.mean([c[k] for c in per_cell]):15.1f}" for k in COLUMNS), flush=True)


if __name__ == "__main__":
    main()
