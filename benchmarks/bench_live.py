"""The app's live step-through: frames per second of tracking and drawing frames.

Builds a small real run as ``bench_app.py`` does (the rendered 60-frame test walk, a briefly
trained graph, tracked with 1000 particles) in a temporary folder, opens it in a viser server
with the scene and the GUI, starts the live filter (``LiveStepper.start``) and then times, frame
after frame, what the "frame" button does (``LiveStepper.finish_frame``: the five stages and the
redraw of particles, best body and the frame's video), what the "stage" button does for one
stage (``next_stage``), and the redraw alone (``SceneView.show_live``). Prints the median and
p95 wall ms and the median thread CPU ms over the frames, and the frames/s of the "frame"
button (target: 60 frames/s, the video's rate).

    python benchmarks/bench_live.py [--particles 1000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np
import viser
from small_runs import app_runs

from app.gui import Gui
from app.runs import Registry
from app.scene import SceneView
from app.stepper import LiveStepper
from app.store import AnnotationStore


def _timed(fn) -> tuple[float, float]:
    start, start_cpu = time.perf_counter(), time.thread_time()
    fn()
    return time.perf_counter() - start, time.thread_time() - start_cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--particles", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3, help="passes over the 60 frames")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp)
        app_runs(data, args.particles, {"runs/r.run.npz": "graph"})
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        registry = Registry(data)
        view = SceneView(server, registry)
        gui = Gui(server, view, registry, AnnotationStore(data / "a.sqlite"))
        run = view.set_run(registry.run_ids()[0])
        for t in range(60):  # warm the video frame cache, as a user who played the run has
            view.show_frame(t)
        stepper = LiveStepper(view)
        frame_times, stage_times, draw_times = [], [], []
        for _ in range(args.repeats):
            stepper.start(run)
            stepper.finish_frame()                      # warm-up frame
            while not stepper.filter.done:
                if stepper.filter.frame % 10 == 5:
                    stage_times.append(_timed(stepper.next_stage))
                    while stepper.filter.stage != 0:
                        stepper.next_stage()
                    continue
                frame_times.append(_timed(stepper.finish_frame))
                state = stepper.filter.state
                draw_times.append(_timed(partial(view.show_live, stepper.filter.frame - 1,
                                                 state.space, state.z, state.weights,
                                                 state.markers)))
        stepper.close()
        gui.close()
        server.stop()
    for name, times in (("frame (five stages + redraw)", frame_times),
                        ("stage (likelihood + redraw)", stage_times),
                        ("redraw alone (SceneView.show_live)", draw_times)):
        wall = 1000 * np.array([t[0] for t in times])
        cpu = 1000 * np.array([t[1] for t in times])
        print(f"live {name}, {args.particles} particles: median {np.median(wall):.2f} ms, "
              f"p95 {np.percentile(wall, 95):.2f} ms wall, {statistics.median(cpu):.2f} ms CPU"
              + (f" -> {1000 / np.median(wall):.1f} frames/s (target 60)"
                 if name.startswith("frame") else ""))


if __name__ == "__main__":
    main()
