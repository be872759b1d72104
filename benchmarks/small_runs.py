"""Small real runs for the app benchmarks, made through the same code a user's commands run.

``app_runs`` (for ``bench_app.py`` and ``bench_live.py``): the rendered 60-frame test walk, a
briefly trained walking graph, and runs of it tracked by the given methods. ``cli_run`` (for
``bench_data_index.py`` and ``durability.py``): a tiny render, one GPDM and a run, made by the
``gpdmgraph`` command line with its output kept quiet.
"""

from __future__ import annotations

import io
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from app import pipeline
from gpdmgraph import datasets
from gpdmgraph.cli import main as cli
from gpdmgraph.graph import learn_graph
from gpdmgraph.graph.io import save_model
from gpdmgraph.graph.segment import SegmentSettings
from gpdmgraph.motion.features import FeatureSpec


def app_runs(data: Path, particles: int, runs: dict[str, str]) -> None:
    """Render ``bundles/b``, learn ``models/m.gpdmgraph.npz``, track ``runs`` (path -> method)."""
    pipeline.render(data, "07_05", "bundles/b", frames="1:60")
    motion = datasets.load("07_01", fps=60)
    spec = FeatureSpec.fit([motion])
    graph = learn_graph(spec, [spec.encode(motion)], SegmentSettings(max_iter=20, n_rounds=1))
    (data / "models").mkdir()
    save_model(graph, data / "models/m.gpdmgraph.npz")
    for run, method in runs.items():
        pipeline.track(data, "bundles/b", "models/m.gpdmgraph.npz", run, method,
                       particles=particles)


def cli_run(bundle: Path, model: Path, run: Path, render_frames: str, train_frames: str,
            iterations: int, particles: int) -> None:
    """Render 07_05 ``render_frames``, train one GPDM on 07_01 and track with it, quietly."""
    quiet = io.StringIO()
    with redirect_stdout(quiet), redirect_stderr(quiet):
        assert cli(["render", "07_05", "--frames", render_frames, "--out", str(bundle)]) == 0
        assert cli(["train", "07_01", "--frames", train_frames, "--method", "gpdm",
                    "--iterations", str(iterations), "--out", str(model)]) == 0
        assert cli(["track", str(bundle), "--model", str(model), "--method", "gpdm",
                    "--particles", str(particles), "--out", str(run)]) == 0
