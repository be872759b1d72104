"""Effective sample size, speed scale and error per block of frames, with ``--filter`` (#12).

    python benchmarks/temper_ess.py RESULTS PROTOCOL METHOD [--cells 0 1 ...] [--block 30]
        [--filter KEY=VALUE ...]

Each cell's render is tracked once with its saved model and filter seed (the experiment's own,
as ``benchmarks/retrack.py`` repeat 0), the filter settings changed by ``--filter`` (e.g.
``likelihood_scale=1`` for the untempered filter). Printed per block of ``--block`` frames, as
means over the cells: the effective sample size (1 / sum of squared weights after the
likelihood, before resampling; of 1000 particles), the weighted mean speed scale of the
particles, and the 15-marker error; then the whole run's.

Measured on 2026-12-21 (/work/t2/results, jogging, 10 cells, the code before 5e6cc62, so
untempered by default), whole run: ESS / mean speed scale / error mm, untempered -> tempered by
0.5 in every frame: graph 390 / 0.932 / 56.4 -> 617 / 0.970 / 49.7, switching 363 / 0.990 /
52.6 -> 570 / 0.960 / 51.4, GPDM 382 / 0.963 / 56.3 -> 622 / 0.930 / 51.4; the gain is in frames
30-59 and 90-126, frames 0-29 cost 3-6 mm more for all three. ``annealing_layers=3``: graph 615
/ 0.959 / 58.2, switching 610 / 0.958 / 63.7 (frames 90-119: 102.5 mm against 71.7).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from retrack import overrides  # noqa: E402

from gpdmgraph.graph import dynamics_for  # noqa: E402
from gpdmgraph.graph.io import load_model  # noqa: E402
from gpdmgraph.track.evaluate import marker_errors  # noqa: E402
from gpdmgraph.track.filter import ParticleFilter  # noqa: E402
from gpdmgraph.track.settings import FilterSettings  # noqa: E402
from gpdmgraph.vision.bundle import CaptureBundle  # noqa: E402


class ScaleFilter(ParticleFilter):
    """The filter, keeping each frame's weighted mean speed scale after the likelihood."""

    def _likelihood(self) -> None:
        super()._likelihood()
        scale = np.exp(self._state["log_speed"]) @ self._pending["weights"]
        self.scales = getattr(self, "scales", [])[: self.frame] + [float(scale)]


def cell_blocks(results: Path, protocol: str, method: str, seed: int,
                settings: FilterSettings) -> np.ndarray:
    """(3, T): ESS, mean speed scale and error per frame of cell ``seed``'s run."""
    cells = results / "cells"
    kind = "gpdm" if method == "gpdm" else "graph"
    dynamics = dynamics_for(load_model(cells / f"{protocol}-{kind}-s{seed}.gpdmgraph.npz"),
                            method)
    with CaptureBundle.open(cells / f"{protocol}-s{seed}-bundle") as bundle, \
            ScaleFilter(dynamics, bundle, bundle.camera, settings=settings,
                        rng=np.random.default_rng(seed)) as pf:
        run = pf.run()
        scales = pf.scales
    errors = marker_errors(run.arrays["estimate_markers"], run.arrays["truth_markers"])
    return np.stack([run.arrays["ess"].astype(float), np.array(scales), errors])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("protocol")
    parser.add_argument("method", choices=("graph", "switching", "gpdm"))
    parser.add_argument("--cells", type=int, nargs="*", default=list(range(10)))
    parser.add_argument("--block", type=int, default=30, help="frames per printed row")
    parser.add_argument("--filter", dest="filter_settings", nargs="*", default=[],
                        metavar="KEY=VALUE", help="numeric FilterSettings fields to replace")
    args = parser.parse_args()
    settings = FilterSettings(particles=1000,
                              **overrides(args.filter_settings, FilterSettings, "--filter"))
    data = np.stack([cell_blocks(args.results, args.protocol, args.method, s, settings)
                     for s in args.cells])
    print(f"{args.protocol} {args.method} {args.filter_settings or 'defaults'}, cells "
          f"{args.cells}: frames, ESS, speed scale, error mm")
    for a in range(0, data.shape[2], args.block):
        ess, scale, error = data[:, :, a:a + args.block].mean(axis=(0, 2))
        print(f"  {a:3d}-{min(a + args.block, data.shape[2]) - 1:3d}  {ess:6.1f}  {scale:5.3f}"
              f"  {error:6.1f}")
    ess, scale, error = data.mean(axis=(0, 2))
    print(f"  whole    {ess:6.1f}  {scale:5.3f}  {error:6.1f}")


if __name__ == "__main__":
    main()
