"""Walking tracking error against the camera's view of the path (why the default azimuth is 30).

For each azimuth (0 is a side view, 90 looks along the path) and each of 3 seeds: trains the
walking GPDM graph with the seed, renders the walking test capture seen from that azimuth with
the seed, and tracks it with the graph, 1000 particles, filter seeds s and s + 3. Prints the mean
error and its root / pose split over the 6 runs of each azimuth. About a minute per azimuth on 2
cores.

    python benchmarks/camera_azimuth.py [30,45,60]
"""

from __future__ import annotations

import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from gpdmgraph import datasets
from gpdmgraph.experiments.tracking import train_model
from gpdmgraph.graph.io import save_model
from gpdmgraph.track.capture import render_motion
from gpdmgraph.track.evaluate import evaluate_run
from gpdmgraph.track.session import track_bundle
from gpdmgraph.track.settings import FilterSettings

SEEDS = (0, 1, 2)


def prepare(folder: Path, seed: int, azimuths: list[float]) -> None:
    """The seed's model and one bundle per azimuth."""
    model = train_model("walking", "graph", seed)
    save_model(model, folder / f"walking-s{seed}.gpdmgraph.npz")
    motion = datasets.protocol("walking").test_motion()
    for azimuth in azimuths:
        render_motion(motion, folder / f"az{azimuth:g}-s{seed}", seed=seed, spec=model.spec,
                      azimuth_deg=azimuth)


def track(folder: Path, azimuth: float, seed: int, filter_seed: int) -> tuple[float, float, float]:
    run = track_bundle(folder / f"az{azimuth:g}-s{seed}", folder / f"walking-s{seed}.gpdmgraph.npz",
                       "graph", FilterSettings(), filter_seed)
    errors = evaluate_run(run)
    return errors["mean_error_mm"], errors["root_error_mm"], errors["pose_error_mm"]


def main() -> None:
    azimuths = [float(a) for a in (sys.argv[1] if len(sys.argv) > 1 else "30,45,60").split(",")]
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(2) as pool:
        folder = Path(tmp)
        list(pool.map(prepare, [folder] * len(SEEDS), SEEDS, [azimuths] * len(SEEDS)))
        jobs = [(a, s, f) for a in azimuths for s in SEEDS for f in (s, s + 3)]
        results = list(pool.map(track, [folder] * len(jobs), *zip(*jobs, strict=True)))
    for azimuth in azimuths:
        runs = np.array([r for (a, _, _), r in zip(jobs, results, strict=True) if a == azimuth])
        error, root, pose = runs.mean(axis=0)
        print(f"azimuth {azimuth:4.0f}: walking graph {error:5.1f} mm over {len(runs)} runs "
              f"(root {root:.1f}, pose {pose:.1f}; runs "
              + ", ".join(f"{e:.1f}" for e in runs[:, 0]) + ")")


if __name__ == "__main__":
    main()
