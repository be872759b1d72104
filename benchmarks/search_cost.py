"""What the relocation's search costs a lost frame (``FilterSettings.relocate_search``).

    python benchmarks/search_cost.py RESULTS [--protocol gesture] [--method graph]
        [--candidates 2000] [--relocated 200] [--repeats 20]

``RESULTS`` is a ``gpdmgraph experiment tracking --out RESULTS`` folder. Cell 0's render is
tracked for 10 frames with its saved model and the default filter, then the search for
``--relocated`` particles among ``--candidates`` training frames is timed on its own (wall ms,
median and least of ``--repeats``), beside the median wall ms of the five stages over frames
2-9. One core, as the filter runs (BLAS on one thread).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from gpdmgraph.graph import dynamics_for
from gpdmgraph.graph.io import load_model
from gpdmgraph.track.filter import ParticleFilter
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.track.stages import STAGES
from gpdmgraph.vision.bundle import CaptureBundle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--protocol", default="gesture")
    parser.add_argument("--method", default="graph", choices=("graph", "gpdm", "switching"))
    parser.add_argument("--candidates", type=int, default=FilterSettings().relocate_search)
    parser.add_argument("--relocated", type=int, default=200,
                        help="particles given a searched pose (the largest share of 1000)")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    cells = args.results / "cells"
    kind = "gpdm" if args.method == "gpdm" else "graph"
    model = dynamics_for(load_model(cells / f"{args.protocol}-{kind}-s0.gpdmgraph.npz"),
                         args.method)
    settings = replace(FilterSettings(), relocate_search=args.candidates)
    with CaptureBundle.open(cells / f"{args.protocol}-s0-bundle") as bundle, \
            ParticleFilter(model, bundle, bundle.camera, settings=settings,
                           rng=np.random.default_rng(0)) as pf:
        pf.init()
        for _ in range(10):
            pf.step()
        for _ in range(STAGES.index("intra_transition")):   # up to the stage that searches
            pf.step_stage()
        chosen = np.arange(min(args.relocated, settings.particles))
        seconds = []
        with pf._blas_limits():
            for _ in range(args.repeats):
                start = time.perf_counter()
                pf._search(chosen)
                seconds.append(time.perf_counter() - start)
        stages = np.median([r.stage_seconds for r in pf.records[2:]], axis=0)
    ms = 1e3 * np.asarray(seconds)
    print(f"search of {args.candidates} candidates for {len(chosen)} particles: median "
          f"{np.median(ms):.1f} ms, least {ms.min():.1f} ms")
    print("a frame's stages (ms, median of frames 2-9): " + ", ".join(
        f"{name} {1e3 * t:.1f}" for name, t in zip(STAGES, stages, strict=True))
        + f"; total {1e3 * stages.sum():.1f}")


if __name__ == "__main__":
    main()
