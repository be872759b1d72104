"""Time from a frame change to the scene update being sent, at 1000 particles, with two runs
compared (target < 50 ms).

Builds two small real runs of one capture (rendered 60-frame capture of the test walk, a
briefly trained graph, tracked with 1000 particles by the graph and by the switching baseline)
in a temporary folder, opens the first in a viser server with the scene and one tab's GUI,
compares it with the second, and times a frame change: ``SceneView.show_frame`` (bodies, the
compared body, frustum video, both runs' particles, lit links, latent trail, 2D overlay, flush)
plus the GUI's per-frame updates (numbers, joint angles, overlay image, weight histogram, ESS,
error and difference cursors). ``--single`` times one run alone, for comparison.

    python benchmarks/bench_app.py [--single]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import viser
from small_runs import app_runs

from app.gui import Gui
from app.runs import Registry
from app.scene import SceneView
from app.store import AnnotationStore


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--single", action="store_true", help="one run, no comparison")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp)
        runs = {"runs/r.run.npz": "graph"}
        if not args.single:
            runs["runs/s.run.npz"] = "switching"
        app_runs(data, 1000, runs)
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        registry = Registry(data)
        view = SceneView(server, registry)
        gui = Gui(server, view, registry, AnnotationStore(data / "a.sqlite"))
        gui.select_run("runs--r")
        if not args.single:
            gui.compare.select(["runs--s"])
            assert len(view.compared) == 1 and gui.coach.diff_plot is not None
        for t in range(60):  # warm the video frame cache
            view.show_frame(t)
        times = []
        for t in np.random.default_rng(0).integers(0, 60, 200):
            start = time.perf_counter()
            view.show_frame(int(t))
            times.append(time.perf_counter() - start)
        gui.close()
        server.stop()
    ms = 1000 * np.array(times)
    what = "one run" if args.single else "two runs compared"
    print(f"frame change -> scene and GUI updates sent, 1000 particles, {what}: "
          f"median {np.median(ms):.2f} ms, p95 {np.percentile(ms, 95):.2f} ms, "
          f"max {ms.max():.2f} ms (target < 50 ms)")


if __name__ == "__main__":
    main()
