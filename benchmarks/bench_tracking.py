"""Tracking speed: frames per second and ms per stage, over 5 runs, at one or more particle counts.

Trains the walking graph, renders the first test frames and tracks them with the graph model
(no annealing), the way ``gpdmgraph track`` does: the next frame is read and observed on the
filter's worker thread while the current one is tracked, so the likelihood stage includes any
wait for it. Each run is a fresh filter with the same seed; the particle counts take turns
(run 1 at every count, then run 2, ...), so a slow spell of a shared machine spreads over all of
them, and 10 untimed frames at each count go first (caches, the compiled kernels loaded).

Per particle count it prints the frames/s of the 5 runs (median, and min-max), then the median
over runs of: wall ms per frame, the process's CPU ms per frame (both threads), each stage's
mean wall ms and the tracking thread's CPU ms in it (CPU time is what other processes' load on
a shared machine inflates much less), and microseconds per particle (ms per frame / particles).

    python benchmarks/bench_tracking.py                  # 1000 particles, 60 frames, 5 runs
    python benchmarks/bench_tracking.py --scaling        # 250, 500, 1000, 2000, 4000 particles
    python benchmarks/bench_tracking.py --particles 1000 4000 --runs 3 --json out.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SCALING = (250, 500, 1000, 2000, 4000)


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 1)[1])
    parser.add_argument("--particles", type=int, nargs="+", default=[1000], metavar="P",
                        help="particle counts to time (default 1000)")
    parser.add_argument("--scaling", action="store_true",
                        help=f"time {', '.join(map(str, SCALING))} particles (the README's table)")
    parser.add_argument("--frames", type=int, default=60, help="frames per run (default 60)")
    parser.add_argument("--runs", type=int, default=5, help="timed runs per count (default 5)")
    parser.add_argument("--json", type=Path, help="also write every run's numbers here")
    args = parser.parse_args(argv)
    if args.scaling:
        args.particles = list(SCALING)
    if min(args.particles) < 1 or args.frames < 2 or args.runs < 1:
        parser.error("particles must be >= 1, frames >= 2 and runs >= 1")
    return args


def warm_up(model, bundle_path: Path, particles: int, frames: int = 10) -> None:
    """Track a few frames untimed (page faults, caches, compiled code loaded)."""
    from gpdmgraph.track.filter import ParticleFilter
    from gpdmgraph.track.settings import FilterSettings
    from gpdmgraph.vision.bundle import CaptureBundle

    with CaptureBundle.open(bundle_path) as bundle:
        with ParticleFilter(model, bundle, bundle.camera,
                            settings=FilterSettings(particles=particles),
                            rng=np.random.default_rng(0)) as pf:
            for _ in range(min(frames, pf.n_frames)):
                pf.step()


def track_once(model, bundle_path: Path, particles: int) -> dict:
    """One fresh filter (seed 0) over the bundle: wall and CPU ms per frame, stage ms, error."""
    from gpdmgraph.track.filter import STAGES, ParticleFilter
    from gpdmgraph.track.settings import FilterSettings
    from gpdmgraph.vision.bundle import CaptureBundle

    with CaptureBundle.open(bundle_path) as bundle:
        with ParticleFilter(model, bundle, bundle.camera,
                            settings=FilterSettings(particles=particles),
                            rng=np.random.default_rng(0)) as pf:
            pf.init()
            cpu = time.process_time()
            run = pf.run()
            cpu = time.process_time() - cpu
    stage_ms = 1000.0 * run["stage_seconds"].mean(axis=0)
    stage_cpu_ms = 1000.0 * pf.cpu_seconds / run.n_frames
    return {"particles": particles, "fps": run.fps,
            "wall_ms": 1000.0 * run.seconds / run.n_frames,
            "cpu_ms": 1000.0 * cpu / run.n_frames,
            "stages_ms": dict(zip(STAGES, stage_ms.tolist(), strict=True)),
            "stages_cpu_ms": dict(zip(STAGES, stage_cpu_ms.tolist(), strict=True)),
            "error_mm": float(run["error_mm"].mean())}


def summarise(runs: list[dict]) -> dict:
    """Median (and min, max of frames/s) over the runs of one particle count."""
    median = statistics.median
    fps = [r["fps"] for r in runs]
    wall = median(r["wall_ms"] for r in runs)
    return {"particles": runs[0]["particles"], "fps": median(fps), "fps_min": min(fps),
            "fps_max": max(fps), "wall_ms": wall, "cpu_ms": median(r["cpu_ms"] for r in runs),
            "stages_ms": {k: median(r["stages_ms"][k] for r in runs) for k in runs[0]["stages_ms"]},
            "stages_cpu_ms": {k: median(r["stages_cpu_ms"][k] for r in runs)
                              for k in runs[0]["stages_cpu_ms"]},
            "us_per_particle": 1000.0 * wall / runs[0]["particles"],
            "cpu_us_per_particle": 1000.0 * sum(median(r["stages_cpu_ms"][k] for r in runs)
                                                for k in runs[0]["stages_cpu_ms"])
            / runs[0]["particles"],
            "error_mm": median(r["error_mm"] for r in runs)}


def table(rows: list[dict], frames: int, n_runs: int) -> str:
    """The Markdown table of :func:`summarise` rows."""
    stages = list(rows[0]["stages_ms"])
    head = (["particles", f"frames/s (median, min-max of {n_runs})", "ms per frame",
             "process CPU ms per frame"] + [f"{s} ms" for s in stages]
            + ["us per particle", "error mm"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = ([str(r["particles"]), f"{r['fps']:.1f} ({r['fps_min']:.1f}-{r['fps_max']:.1f})",
                  f"{r['wall_ms']:.2f}", f"{r['cpu_ms']:.2f}"]
                 + [f"{r['stages_ms'][s]:.2f} ({r['stages_cpu_ms'][s]:.2f})" for s in stages]
                 + [f"{r['us_per_particle']:.2f} ({r['cpu_us_per_particle']:.2f})",
                    f"{r['error_mm']:.1f}"])
        lines.append("| " + " | ".join(cells) + " |")
    return ("\n".join(lines) + f"\n\n{frames} frames of the walking test motion per run; medians "
            "over the runs. Stage columns: wall ms per frame (the tracking thread's CPU ms). "
            "us per particle: wall ms per frame / particles (the stages' CPU, the same way). "
            "Process CPU includes the worker thread that observes the next frame.")


def main(argv: list[str] | None = None) -> None:
    from gpdmgraph import datasets
    from gpdmgraph.experiments.tracking import train_model
    from gpdmgraph.track.capture import render_motion

    args = _arguments(argv)
    print("training the walking graph and rendering the capture...", file=sys.stderr)
    model = train_model("walking", "graph")
    motion = datasets.protocol("walking").test_motion().select(1, args.frames)
    runs: dict[int, list[dict]] = {p: [] for p in args.particles}
    with tempfile.TemporaryDirectory() as tmp:
        path = render_motion(motion, Path(tmp) / "bundle", seed=0, spec=model.spec)
        for p in args.particles:                      # warm-up: caches, compiled code, pages
            warm_up(model, path, p)
        for i in range(args.runs):
            for p in args.particles:
                runs[p].append(track_once(model, path, p))
                print(f"run {i + 1}/{args.runs}, {p} particles: {runs[p][-1]['fps']:.1f} "
                      "frames/s", file=sys.stderr, flush=True)
    rows = [summarise(runs[p]) for p in args.particles]
    print(table(rows, args.frames, args.runs))
    if args.json is not None:
        args.json.write_text(json.dumps({"summary": rows, "runs": runs}, indent=1) + "\n")


if __name__ == "__main__":
    main()
