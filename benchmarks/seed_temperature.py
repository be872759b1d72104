"""Eqs. 11-14 seeding: how sharp a seed's weight should be, tracked on an experiment's cells.

Run: ``python benchmarks/seed_temperature.py RESULTS PROTOCOL METHOD TEMPERATURE SEED...``, with
``RESULTS`` the folder of a ``gpdmgraph experiment tracking --out RESULTS`` run. For each seed it
tracks that cell's render with that cell's model and filter seed, the model's
``seed_temperature`` replaced (0.5 is the default; about the number of seeds, e.g. 17, gives the
paper's Eq. 12, whose weights are almost equal), and prints the mean and largest frame error
next to the experiment's own result for the cell, paired.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from gpdmgraph.graph import dynamics_for
from gpdmgraph.graph.io import load_model
from gpdmgraph.track.filter import ParticleFilter
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.vision.bundle import CaptureBundle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("protocol")
    parser.add_argument("method", choices=("graph", "gpdm", "switching"))
    parser.add_argument("temperature", type=float)
    parser.add_argument("seeds", type=int, nargs="+")
    args = parser.parse_args()
    cells = args.results / "cells"
    kind = "gpdm" if args.method == "gpdm" else "graph"
    for seed in args.seeds:
        model = load_model(cells / f"{args.protocol}-{kind}-s{seed}.gpdmgraph.npz")
        original = model.settings.seed_temperature
        model.settings = replace(model.settings, seed_temperature=args.temperature)
        with CaptureBundle.open(cells / f"{args.protocol}-s{seed}-bundle") as bundle:
            pf = ParticleFilter(dynamics_for(model, args.method), bundle, bundle.camera,
                                settings=FilterSettings(particles=1000),
                                rng=np.random.default_rng(seed))
            err = pf.run()["error_mm"]
        own = json.loads((cells / f"{args.protocol}-{args.method}-s{seed}.json").read_text())
        print(f"{args.protocol} {args.method} seed {seed}: temperature {args.temperature:g} "
              f"mean {err.mean():.1f} mm (largest frame {err.max():.1f}); the experiment's "
              f"(temperature {original:g}): {own['mean_error_mm']:.1f} mm", flush=True)


if __name__ == "__main__":
    main()
