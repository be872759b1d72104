"""The app's background job kinds, each a chain of library calls, and the bundled demo.

Every job takes JSON parameters whose paths are relative to the data folder (checked with
:func:`app.runs.inside`), reports progress, and returns what it wrote. ``make_demo`` is what
``gpdmgraph serve`` with no run opens on: the walking protocol's graph, a rendered test capture
and a tracking run, made once under ``<data>/demo``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from app.exports import overlay_path, overlay_video
from app.jobs import JobFn, Report
from app.runs import Registry, inside
from gpdmgraph import datasets
from gpdmgraph.errors import InputError
from gpdmgraph.motion import Motion, load_motion
from gpdmgraph.motion.motion import parse_frames


def _motion(data_dir: Path, mocap: str, fps: float, frames: str | None) -> Motion:
    """A bundled motion by short name, or a mocap file inside the data folder."""
    if mocap in datasets.names():
        motion = datasets.load(mocap, fps=fps)
    else:
        motion = load_motion(inside(data_dir, mocap)).resample(fps)
    return parse_frames(str(frames) if frames else None, motion)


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
    from gpdmgraph.track.filter import FilterSettings
    from gpdmgraph.track.session import track_bundle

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


def _reporter(report: Report, start: float, span: float, what: str):
    def progress(done: int, total: int) -> None:
        report(start + span * done / max(total, 1), f"{what} {done}/{total}")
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


def job_kinds(data_dir: Path, registry: Registry | None = None,
              api_url: str = "") -> dict[str, JobFn]:
    """The job kinds the API offers, bound to the data folder (and its run registry).

    ``api_url`` is the REST server's address (``http://127.0.0.1:8000/``): results carry
    absolute links to it, so a link shown in the 3D scene (another port) still downloads."""
    registry = registry if registry is not None else Registry(data_dir)

    def render_job(params: dict, report: Report) -> dict:
        """{mocap: bundled name or file, out: bundle folder, frames?: 'A:B', fps?: 60, seed?}"""
        path = render(data_dir, str(params["mocap"]), str(params["out"]), params.get("frames"),
                      float(params.get("fps", 60.0)), int(params.get("seed", 0)),
                      progress=_reporter(report, 0.0, 1.0, "rendering"))
        return {"bundle": path.relative_to(data_dir).as_posix()}

    def train_job(params: dict, report: Report) -> dict:
        """{mocap: [names or files], out: model file, method?: graph|gpdm, frames?, fps?}"""
        mocap = params["mocap"]
        path = train(data_dir, [mocap] if isinstance(mocap, str) else list(mocap),
                     str(params["out"]), str(params.get("method", "graph")),
                     params.get("frames"), float(params.get("fps", 60.0)),
                     progress=_reporter(report, 0.0, 1.0, "training"))
        return {"model": path.relative_to(data_dir).as_posix()}

    def track_job(params: dict, report: Report) -> dict:
        """{bundle: folder, model: file, out: run file, method?: graph|gpdm|switching,
        particles?: 1000, seed?: 0}"""
        track(data_dir, str(params["bundle"]), params.get("model"), str(params["out"]),
              str(params.get("method", "graph")), int(params.get("particles", 1000)),
              int(params.get("seed", 0)), progress=_reporter(report, 0.0, 1.0, "tracking"))
        return {"run": str(params["out"])}

    def demo_job(params: dict, report: Report) -> dict:
        """{particles?: 1000}: train the walking graph, render the test capture, track."""
        return {"run": make_demo(data_dir, report, int(params.get("particles", 1000)))}

    def overlay_job(params: dict, report: Report) -> dict:
        """{run: run id, truth?: true}: the video with the tracked body (and the truth) drawn
        over it, as H.264 MP4 under exports/."""
        run_id = str(params["run"])
        try:
            run = registry.run(run_id)
        except KeyError:
            raise InputError(f"unknown run {run_id!r}") from None
        if run.bundle_path is None:
            raise InputError(f"run {run_id!r} has no capture bundle on disk")
        video = registry.video(run.bundle_path)
        out = overlay_path(data_dir, run_id)
        out.parent.mkdir(parents=True, exist_ok=True)
        frames = min(run.n_frames, video.n_frames)
        overlay_video(run, video, out, truth=bool(params.get("truth", True)),
                      progress=lambda done: report(done / frames,
                                                   f"drawing frame {done}/{frames}"))
        download = f"/api/runs/{run_id}/export/overlay.mp4"
        return {"run": run_id, "file": out.relative_to(data_dir).as_posix(),
                "download": download, "url": api_url.rstrip("/") + download}

    return {"render": _checked(render_job), "train": _checked(train_job),
            "track": _checked(track_job), "demo": demo_job, "overlay": _checked(overlay_job)}


def _checked(fn: JobFn) -> JobFn:
    """A job that turns a missing parameter into an InputError naming it."""

    def run(params: dict, report: Report) -> dict:
        try:
            return fn(params, report)
        except KeyError as exc:
            raise InputError(f"job parameter {exc.args[0]!r} is missing") from None

    run.__doc__ = fn.__doc__
    return run
