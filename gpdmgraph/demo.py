"""The main job on the bundled data: learn a GPDM graph on the walk, render its test capture,
track it, and report the error. ``gpdmgraph demo`` runs it and opens the app on the result;
``gpdmgraph serve`` with no run makes it on first use.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gpdmgraph import datasets
from gpdmgraph.graph import learn_model
from gpdmgraph.graph.io import load_model, save_model
from gpdmgraph.graph.segment import SegmentSettings
from gpdmgraph.track.capture import render_motion
from gpdmgraph.track.session import track_bundle
from gpdmgraph.track.settings import FilterSettings

Progress = Callable[[float, str], None]
"""progress(fraction done in [0, 1], what is happening)."""

MODEL_NAME = "walking.gpdmgraph.npz"
BUNDLE_NAME = "walking-test"
RUN_NAME = "walking-graph.run.npz"


@dataclass(frozen=True)
class DemoResult:
    """What the demo wrote and measured."""

    model: Path
    bundle: Path
    run: Path
    segments: int
    candidates: int
    train_seconds: float | None
    """Seconds spent learning the model; None when the model already in the folder was used."""
    track_fps: float
    mean_error_mm: float
    reused: tuple[str, ...] = ()
    """What was found in the folder and not made again: ``model``, ``capture`` (the run is
    always tracked again)."""


def make_demo(out_dir: str | Path, particles: int = 1000, seed: int = 0,
              progress: Progress | None = None, test_frames: int | None = None,
              segment_settings: SegmentSettings | None = None) -> DemoResult:
    """Walking protocol, graph method; reuses the model and capture already in ``out_dir``.

    ``test_frames`` keeps only the first frames of the test capture and ``segment_settings``
    replaces the learning defaults: the tests make a quick demo with both, by this same path.
    """
    report = progress or (lambda _fraction, _what: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    walking = datasets.protocol("walking")
    model_path, bundle_path, run_path = out / MODEL_NAME, out / BUNDLE_NAME, out / RUN_NAME
    train_seconds: float | None = None
    reused: list[str] = []
    if model_path.is_file():
        graph = load_model(model_path)
        reused.append("model")
    else:
        report(0.0, "learning the walking graph")
        start = time.perf_counter()
        graph = learn_model(walking.training_motions(), "graph", segment_settings,
                            callback=lambda done, total: report(0.4 * done / max(total, 1),
                                                                "learning the walking graph"))
        train_seconds = time.perf_counter() - start
        save_model(graph, model_path)
    test = walking.test_motion()
    if test_frames is not None:
        test = test.select(1, min(int(test_frames), test.n_frames))
    if (bundle_path / "camera.json").is_file():
        reused.append("capture")
    else:
        report(0.4, "rendering the test capture")
        render_motion(test, bundle_path, seed=seed, spec=graph.spec,
                      progress=lambda i: report(0.4 + 0.1 * i / test.n_frames, "rendering"))
    report(0.5, "tracking")
    frames = test.n_frames
    run = track_bundle(bundle_path, model_path, "graph", FilterSettings(particles=particles),
                       seed, out=run_path,
                       progress=lambda i: report(0.5 + 0.5 * i / frames, "tracking"))
    report(1.0, "done")
    return DemoResult(model=model_path, bundle=bundle_path, run=run_path,
                      segments=graph.n_spaces, candidates=len(graph.candidates.space),
                      train_seconds=train_seconds, track_fps=run.fps,
                      mean_error_mm=float(np.mean(run["error_mm"])), reused=tuple(reused))
