"""Tracking speed: frames per second at 1000 particles (no annealing), and time per stage.

Trains the walking graph, renders the first 90 test frames and tracks them with the graph
model; the likelihood stage includes reading the frame and its foreground/edge maps. Also times
``FeatureSpec.markers`` for 1000 poses (the mapping stage's forward kinematics).

    /work/venv/bin/python benchmarks/bench_tracking.py [--particles 1000] [--frames 90]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from gpdmgraph import datasets
from gpdmgraph.experiments.tracking import train_model
from gpdmgraph.track.capture import render_motion
from gpdmgraph.track.filter import STAGES, FilterSettings, ParticleFilter
from gpdmgraph.vision.bundle import CaptureBundle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--particles", type=int, default=1000)
    parser.add_argument("--frames", type=int, default=90)
    args = parser.parse_args()
    model = train_model("walking", "graph")
    motion = datasets.protocol("walking").test_motion().select(1, args.frames)
    with tempfile.TemporaryDirectory() as tmp:
        path = render_motion(motion, Path(tmp) / "bundle", seed=0, spec=model.spec)
        with CaptureBundle.open(path) as bundle:
            pf = ParticleFilter(model, bundle, bundle.camera,
                                settings=FilterSettings(particles=args.particles),
                                rng=np.random.default_rng(0))
            run = pf.run()
    stage_ms = 1000 * run["stage_seconds"].mean(axis=0)
    print(f"{run.n_frames} frames x {args.particles} particles: {run.fps:.1f} frames/s "
          f"({1000 * run.seconds / run.n_frames:.1f} ms per frame; target 30 frames/s)")
    for name, ms in zip(STAGES, stage_ms, strict=True):
        print(f"  {name:17s} {ms:7.2f} ms")
    print(f"  mean error {run['error_mm'].mean():.1f} mm")
    rng = np.random.default_rng(1)
    poses = model.decode(rng.integers(0, model.n_spaces, args.particles),
                         rng.normal(size=(args.particles, model.latent_dim)))
    ground, heading = rng.normal(size=(args.particles, 2)), rng.normal(size=args.particles)
    start = time.perf_counter()
    for _ in range(20):
        model.spec.markers(poses, ground, heading)
    print(f"  spec.markers for {args.particles} poses: "
          f"{1000 * (time.perf_counter() - start) / 20:.2f} ms")


if __name__ == "__main__":
    main()
