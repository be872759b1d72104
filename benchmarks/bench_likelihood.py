"""Time the likelihood of 1000 poses on one 640 x 480 frame of the rendered 07_05 walk.

Run: ``python benchmarks/bench_likelihood.py [--poses 1000] [--repeats 50]``. Prints the time per
call (median over repeats) of ``log_likelihood``, of each of its stages, and of building one
Observation (done once per frame), with BLAS on one thread as the filter runs it. Target:
under 15 ms for 1000 poses on a 2-core machine.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import numpy as np
from threadpoolctl import threadpool_limits

from gpdmgraph import datasets
from gpdmgraph.motion import landmark_indices, load_motion
from gpdmgraph.vision import likelihood as lik
from gpdmgraph.vision.body import BodyModel
from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.camera import Camera
from gpdmgraph.vision.observe import Observation
from gpdmgraph.vision.render import render_capture


def _median_ms(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    motion = load_motion(datasets.path("07_05")).resample(60).select(1, 150)
    landmarks = motion.joint_positions()[:, landmark_indices(motion.skeleton)]
    camera = Camera.default_for(motion.root_positions)
    body = BodyModel.from_markers(landmarks[:, :15])
    with tempfile.TemporaryDirectory() as tmp:
        bundle = CaptureBundle.open(render_capture(landmarks[70:71], camera, tmp, seed=0))
        frame = bundle.frame(0)
        background = bundle.background
        bundle.close()
    rng = np.random.default_rng(0)
    poses = (landmarks[70, :15][None] + rng.normal(0, 40, (args.poses, 15, 3))).astype(np.float32)
    obs = Observation.from_frame(frame, background)
    settings = lik.LikelihoodSettings()
    cones = lik.project_cones(poses, camera, body)
    rows = {
        "observation (once per frame)": lambda: Observation.from_frame(frame, background),
        "project cones": lambda: lik.project_cones(poses, camera, body),
        "edge term": lambda: lik.edge_cost(cones, obs, settings),
        "outside term": lambda: lik.outside_cost(cones, obs, settings),
        "uncovered term": lambda: lik.uncovered_cost(cones, obs, settings),
        f"log_likelihood, {args.poses} poses": lambda: lik.log_likelihood(poses, obs, camera,
                                                                          body, settings),
    }
    with threadpool_limits(1, user_api="blas"):  # as the particle filter runs it
        for name, fn in rows.items():
            print(f"{name:<36} {_median_ms(fn, args.repeats):8.2f} ms")


if __name__ == "__main__":
    main()
