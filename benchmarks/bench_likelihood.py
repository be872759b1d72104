"""Time the likelihood of 1000 poses on one 640 x 480 frame of the rendered 07_05 walk.

Run: ``python benchmarks/bench_likelihood.py [--poses 1000] [--repeats 50]``. Prints, per call,
the minimum and median over repeats of the wall time and of the thread's CPU time (which other
processes on a shared machine inflate much less) of: building one Observation (done once per
frame, on the filter's worker thread), projecting the cones, the compiled ``log_likelihood``,
and the numpy reference of the same costs (``tests/reference_likelihood.py``, the vectorised
implementation the kernel replaced). The rows take turns within each repeat, so a slow spell
hits all of them. BLAS runs on one thread, as in the filter. Target: 6 ms for 1000 poses.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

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

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference_likelihood import reference_terms  # noqa: E402  (the tests' numpy reference)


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
    poses = landmarks[70, :15][None] + rng.normal(0, 40, (args.poses, 15, 3))
    obs = Observation.from_frame(frame, background)
    settings = lik.LikelihoodSettings()
    rows = {
        "observation (once per frame)": lambda: Observation.from_frame(frame, background),
        "project cones": lambda: lik.project_cones(poses, camera, body),
        f"log_likelihood, {args.poses} poses": lambda: lik.log_likelihood(poses, obs, camera,
                                                                          body, settings),
        "numpy reference of the costs": lambda: reference_terms(poses, obs, camera, body,
                                                                settings),
    }
    lik.warm_up()
    wall: dict[str, list[float]] = {name: [] for name in rows}
    cpu: dict[str, list[float]] = {name: [] for name in rows}
    with threadpool_limits(1, user_api="blas"):  # as the particle filter runs it
        for fn in rows.values():
            fn()
        for _ in range(args.repeats):
            for name, fn in rows.items():
                start, start_cpu = time.perf_counter(), time.thread_time()
                fn()
                cpu[name].append(time.thread_time() - start_cpu)
                wall[name].append(time.perf_counter() - start)
    print(f"{'ms per call':<36} {'wall min':>9} {'median':>8} {'CPU min':>9} {'median':>8}")
    for name in rows:
        print(f"{name:<36} {1e3 * min(wall[name]):9.2f} {1e3 * statistics.median(wall[name]):8.2f}"
              f" {1e3 * min(cpu[name]):9.2f} {1e3 * statistics.median(cpu[name]):8.2f}")


if __name__ == "__main__":
    main()
