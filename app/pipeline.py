"""The chains of library calls behind the app's jobs (:mod:`app.job_kinds`), and the demo.

Paths are relative to the data folder (checked with :func:`app.runs.inside`). ``make_demo`` is what
``gpdmgraph serve`` with no run opens on: the walking protocol's graph, a rendered test capture
and a tracking run, made once under ``<data>/demo``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from app.jobs import Report
from app.runs import inside
from gpdmgraph import datasets
from gpdmgraph.motion import Motion, load_motion
from gpdmgraph.motion.motion import parse_frames


def load(data_dir: Path, mocap: str, fps: float | None) -> Motion:
    """A bundled motion by short name, or a mocap file inside the data folder, at ``fps`` (at
    its own rate when None)."""
    if mocap in datasets.names():
        return datasets.load(mocap, fps=fps)
    motion = load_motion(inside(data_dir, mocap))
    return motion if fps is None else motion.resample(fps)


def frames_of(motion: Motion, frames: str | None) -> Motion:
    """The frame range ``A:B`` (1-based, inclusive; all when empty) of a motion."""
    return parse_frames(str(frames) if frames else None, motion)


def _motion(data_dir: Path, mocap: str, fps: float, frames: str | None) -> Motion:
    return frames_of(load(data_dir, mocap, fps), frames)


def render(data_dir: Path, mocap: str, out: str, frames: str | None = None, fps: float = 60.0,
           seed: int = 0, progress: Callable[[int, int], None] | None = None) -> Path:
    """Render a capture bundle of a motion (as ``gpdmgraph render`` does)."""
    from gpdmgraph.track.capture import render_motion

    motion = _motion(data_dir, mocap, fps, frames)
    n = motion.n_frames
    return render_motion(motion, inside(data_dir, out), seed=seed,
                         progress=None if progress is None else lambda i: progress(i, n))


def train(data_dir: Path, mocap: list[str], out: str, method: str = "graph",
          frames: str | None = None, fps: float = 60.0,
          progress: Callable[[int, int], None] | None = None) -> Path:
    """Train a GPDM graph (or one GPDM) on mocap sequences and save the model file."""
    from gpdmgraph.graph import learn_model
    from gpdmgraph.graph.io import save_model

    motions = [_motion(data_dir, m, fps, frames) for m in mocap]
    model = learn_model(motions, method, callback=progress)
    path = inside(data_dir, out)
    path.parent.mkdir(parents=True, exist_ok=True)
    return save_model(model, path)


def track(data_dir: Path, bundle: str, model: str | None, out: str, method: str = "graph",
          particles: int = 1000, seed: int = 0,
          progress: Callable[[int, int], None] | None = None) -> Path:
    """Track a capture bundle with a model and save the run files."""
    from gpdmgraph.track.session import track_bundle
    from gpdmgraph.track.settings import FilterSettings

    bundle_dir = inside(data_dir, bundle)
    model_path = None if not model else inside(data_dir, model)
    out_path = inside(data_dir, out)
    settings = FilterSettings(particles=int(particles))
    frames = _bundle_frames(bundle_dir)
    track_bundle(bundle_dir, model_path, method, settings, int(seed), out=out_path,
                 progress=None if progress is None else lambda i: progress(i, frames))
    return out_path


def _bundle_frames(bundle_dir: Path) -> int:
    from gpdmgraph.vision.bundle import CaptureBundle

    with CaptureBundle.open(bundle_dir) as opened:
        return len(opened)


def reporter(report: Report, what: str) -> Callable[[int, int], None]:
    """``progress(done, total)`` for the chains above, as a job's ``report(fraction, message)``."""
    def progress(done: int, total: int) -> None:
        report(done / max(total, 1), f"{what} {done}/{total}")
    return progress


def make_demo(data_dir: Path, report: Report, particles: int = 1000) -> str:
    """The bundled demo (walking protocol, graph method) in ``<data>/demo``, made once by
    :func:`gpdmgraph.demo.make_demo`; returns its run path relative to the data folder."""
    from gpdmgraph.demo import RUN_NAME
    from gpdmgraph.demo import make_demo as make

    run = Path("demo") / RUN_NAME
    if not (data_dir / run).is_file():
        make(data_dir / "demo", particles=particles, progress=report)
    return run.as_posix()
