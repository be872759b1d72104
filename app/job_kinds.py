"""The job kinds the app offers, each a form (a pydantic model) over a chain in :mod:`app.pipeline`.

Every field has a default where one makes sense, limits, and a description the jobs page shows
as help; ``json_schema_extra={"x-choices": ...}`` tells the page which listing fills a field's
suggestions (``bundles``, ``models``, ``runs``, ``mocap``). Paths are relative to the data
folder. Outputs are never overwritten unless ``overwrite`` is set: left empty, ``out`` becomes
a free name (``runs/walking-test-graph-seed0.run.npz``, then ``...-2.run.npz``).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from app import folders, pipeline
from app.convert import convert_to_mp4
from app.exports import overlay_path, overlay_video
from app.jobs import JobKind, JobParamError, Report
from app.runs import MODEL_SUFFIX, RUN_SUFFIX, PathOutsideError, Registry, inside
from gpdmgraph import datasets
from gpdmgraph.errors import InputError, ModelFileError
from gpdmgraph.gp.io import read_npz
from gpdmgraph.graph.io import read_header

FRAMES_PATTERN = r"^\d*:\d*$"
Taken = Callable[[Path], bool]
MAX_PARTICLES = 20_000


def _choices(source: str) -> dict:
    return {"x-choices": source}


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid")


def check_frame_range(value: str | None) -> str | None:
    """A frame range ``A:B`` whose ends are in order and 1-based, refused before a job starts
    (a job for ``5:2`` started and then failed saying the frames "are outside" the take)."""
    if not value:
        return value
    first, _, last = value.partition(":")
    if first and int(first) < 1:
        raise ValueError(f"frames {value}: frames are counted from 1")
    if first and last and int(first) > int(last):
        raise ValueError(f"frames {value}: the first frame is after the last")
    return value


class RenderParams(_Params):
    """Render a monocular capture bundle (video, camera, background, truth) of a motion."""

    mocap: str = Field(min_length=1, examples=["07_05"], json_schema_extra=_choices("mocap"),
                       description="a bundled motion (07_05, ...) or a mocap file in the data "
                                   "folder (.amc with its .asf, .bvh)")
    frames: str | None = Field(None, pattern=FRAMES_PATTERN, examples=["1:150"],
                               description="frame range A:B, 1-based and inclusive (all when "
                                           "empty)")
    fps: float = Field(60.0, gt=0, le=240, allow_inf_nan=False,
                       description="frame rate of the video")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="seed of the rendering noise")
    out: str | None = Field(None, description="bundle folder to write (empty: a free name "
                                              "under bundles/)")
    overwrite: bool = Field(False, description="replace an existing bundle of that name")

    @field_validator("frames")
    @classmethod
    def _frames_in_order(cls, value: str | None) -> str | None:
        return check_frame_range(value)


class TrainParams(_Params):
    """Learn a GPDM graph (or one GPDM) from mocap sequences and save the model file."""

    mocap: list[str] = Field(min_length=1, examples=[["07_01", "07_02"]],
                             json_schema_extra=_choices("mocap"),
                             description="training sequences: bundled motions or mocap files "
                                         "in the data folder (comma separated)")
    method: Literal["graph", "gpdm"] = Field("graph", description="graph of GPDMs, or one GPDM")
    frames: str | None = Field(None, pattern=FRAMES_PATTERN,
                               description="frame range A:B of every sequence (all when empty)")
    fps: float = Field(60.0, gt=0, le=240, allow_inf_nan=False,
                       description="frame rate the mocap is resampled to")
    out: str | None = Field(None, description=f"model file (*{MODEL_SUFFIX}) to write (empty: "
                                              "a free name under models/)")
    overwrite: bool = Field(False, description="replace an existing model file of that name")

    @field_validator("frames")
    @classmethod
    def _frames_in_order(cls, value: str | None) -> str | None:
        return check_frame_range(value)

    @field_validator("mocap", mode="before")
    @classmethod
    def _one_or_many(cls, value: object) -> object:
        if isinstance(value, str):
            return [part.strip() for part in value.split(",") if part.strip()]
        return value


class TrackParams(_Params):
    """Track a capture bundle with a learned model; the run opens in the app."""

    bundle: str = Field(min_length=1, examples=["demo/walking-test"],
                        json_schema_extra=_choices("bundles"),
                        description="capture bundle folder in the data folder")
    model: str | None = Field(None, examples=["demo/walking.gpdmgraph.npz"],
                              json_schema_extra=_choices("models"),
                              description=f"model file (*{MODEL_SUFFIX}); needed by every "
                                          "method but truth")
    method: Literal["graph", "gpdm", "switching", "truth"] = Field(
        "graph", description="graph of GPDMs (the paper's), one GPDM, switching GPDM, or the "
                             "true poses replayed (a sanity check)")
    particles: int = Field(1000, ge=10, le=MAX_PARTICLES, description="particles of the filter")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="seed of the particle filter")
    out: str | None = Field(None, description=f"run file (*{RUN_SUFFIX}) to write (empty: a "
                                              "free name under runs/)")
    overwrite: bool = Field(False, description="replace an existing run file of that name")


class DemoParams(_Params):
    """Make the bundled demo: learn the walking graph, render its test capture, track it."""

    particles: int = Field(1000, ge=10, le=MAX_PARTICLES, description="particles of the filter")


class OverlayParams(_Params):
    """Draw the tracked body (and the truth) over a run's video, as H.264 MP4 under exports/."""

    run: str = Field(min_length=1, json_schema_extra=_choices("runs"), description="run id")
    truth: bool = Field(True, description="draw the ground truth too, when the run has it")
    overwrite: bool = Field(True, description="replace this run's previous overlay export")


class ConvertParams(_Params):
    """Convert an uploaded .avi or .mov video to the .mp4 a capture bundle reads (started by
    ``POST /api/uploads``, which receives the file first; not from a form)."""

    received: str = Field(min_length=1, description="the upload as received (a hidden file "
                                                    "beside out), removed when the job ends")
    name: str = Field(min_length=1, description="the name it was uploaded as")
    out: str = Field(min_length=1, description="the .mp4 to write")
    overwrite: bool = Field(False, description="replace a file of that name (never one in use)")
    limit_bytes: int | None = Field(None, ge=1, description="largest .mp4 kept (the upload "
                                                           "limit)")
    made: list[str] = Field(default_factory=list,
                            description="the folders the upload made for it, outermost first: "
                                        "removed when the job ends with nothing in them")


CONVERT_LANE = "convert"
"""The conversions' own worker (:attr:`app.jobs.JobKind.lane`): an upload is converted while a
learning or tracking job runs, one conversion at a time."""

CONVERT_SHARE = 0.9
"""Of a conversion's progress, the share of reading and re-encoding the frames; the rest is
reading the .mp4 back to check it (here 5 % of the time for a plain picture, 17 % for noise at
640 x 480: the check decodes every frame but neither converts colours nor encodes)."""


def convert_progress(report: Report) -> Callable[[int, int, str], None]:
    """``convert_to_mp4``'s progress as a job's: frames converted over frames declared (then
    frames checked over frames converted), with the frame counts in the message."""
    def progress(done: int, total: int, stage: str) -> None:
        if stage == "converting":
            of = f"/{total}" if total else " (the file does not say how many)"
            report(CONVERT_SHARE * done / total if total else 0.0,
                   f"converting frame {done}{of}")
        else:
            report(CONVERT_SHARE + (1 - CONVERT_SHARE) * done / max(total, 1),
                   f"checking the .mp4: frame {done}/{total}")
    return progress


def free_name(data_dir: Path, folder: str, stem: str, suffix: str,
              taken: Callable[[Path], bool]) -> str:
    """``folder/stem+suffix``, or with ``-2``, ``-3``, ... until the name is not ``taken``
    (no such file, and no queued job will write one)."""
    candidate, n = f"{folder}/{stem}{suffix}", 1
    while taken(data_dir / candidate):
        n += 1
        candidate = f"{folder}/{stem}-{n}{suffix}"
    return candidate


def _inside(data_dir: Path, name: str, value: str) -> Path:
    try:
        return inside(data_dir, value)
    except PathOutsideError as exc:
        raise JobParamError([(name, str(exc))], status=403) from None


def _check_mocap(data_dir: Path, names: list[str], field: str) -> None:
    for name in names:
        if name in datasets.names():
            continue
        if not _inside(data_dir, field, name).is_file():
            raise JobParamError([(field, f"{name!r} is neither a bundled motion "
                                         f"({', '.join(datasets.names())}) nor a file in the "
                                         "data folder")])


def _check_distinct(data_dir: Path, names: list[str], field: str) -> None:
    """Each take once (``07_01`` and its alias ``walk`` are one file; the frame range applies
    to every take, so a take named twice is learned twice)."""
    seen: dict[Path, str] = {}
    for name in names:
        path = datasets.path(name) if name in datasets.names() else \
            _inside(data_dir, field, name)
        key = path.resolve()
        if key in seen:
            raise JobParamError([(field, f"{seen[key]} and {name} are the same take; give "
                                         "each take once")])
        seen[key] = name


def _check_frames(data_dir: Path, names: list[str], frames: str | None, fps: float) -> None:
    """Each take loads and holds the frame range, checked before a job starts: the error is
    under the field the user filled (``mocap``, ``frames``), not a failed job's line."""
    for name in names:
        try:
            motion = pipeline.load(data_dir, name, None)
        except InputError as exc:
            raise JobParamError([("mocap", web_words(str(exc), data_dir))]) from None
        try:  # a rate that does not divide the take's is the fps field's error, not mocap's
            motion = motion.resample(fps)
        except InputError:
            raise JobParamError([("fps", f"{fps:g} fps does not divide {name}'s {motion.fps:g} "
                                         f"fps; choose one that does (e.g. {motion.fps / 2:g} "
                                         f"or {motion.fps / 4:g})")]) from None
        if not frames:
            continue
        try:
            motion = pipeline.frames_of(motion, frames)
        except InputError:
            raise JobParamError([("frames", f"frames {frames} are outside {name}'s "
                                            f"1:{motion.n_frames} (at {fps:g} fps)")]) from None


def _model_method(data_dir: Path, value: str) -> str:
    """The method a model file was learned with (``graph`` or ``gpdm``), from its header."""
    try:
        return str(read_header(read_npz(inside(data_dir, value), ModelFileError))["method"])
    except ModelFileError as exc:
        why = str(exc).removeprefix(f"{exc.path}: ") if exc.path else str(exc)
        raise JobParamError([("model", f"{value} is not a model this app can read: "
                                       f"{web_words(why, data_dir)}")]) from None


def _check_method(data_dir: Path, p: TrackParams, bundle_dir: Path) -> None:
    """The method fits the model and the bundle, before a job starts (a job failed saying
    ``--method graph needs a model trained with --method graph`` or ``--init-pose``: flags the
    jobs page does not have)."""
    has_truth = (bundle_dir / "truth.npz").is_file()
    if p.method == "truth":
        if not has_truth:
            raise JobParamError([("method", f"method 'truth' replays the capture's true poses, "
                                            f"and {p.bundle} has no truth.npz")])
        return
    if not has_truth:
        raise JobParamError([("bundle", f"{p.bundle} has no truth.npz (your own video): the "
                                        "filter needs the first frame's pose, which this form "
                                        "cannot give; track it on the command line with "
                                        f"gpdmgraph track {p.bundle} --init-pose POSE.json "
                                        "(README, Tracking your own video)")])
    learned = _model_method(data_dir, p.model or "")
    if learned == "gpdm" and p.method != "gpdm":
        raise JobParamError([("method", f"method {p.method!r} needs a model learned with "
                                        f"method 'graph'; {p.model} is one GPDM: choose method "
                                        "'gpdm', or a graph model")])
    if learned == "graph" and p.method == "gpdm":
        raise JobParamError([("method", f"method 'gpdm' needs a model learned with method "
                                        f"'gpdm'; {p.model} is a GPDM graph: choose method "
                                        "'graph' or 'switching', or a one-GPDM model")])


_FLAG = re.compile(r"--([a-z][a-z-]*)")
_PHRASES = (
    ("pass --skeleton ASF", "put its .asf beside it in the data folder"),
    ("give an initial pose (--init-pose)", "the jobs page cannot give the first frame's pose: "
                                           "track it on the command line with gpdmgraph track "
                                           "--init-pose"),
)


def web_words(message: str, data_dir: Path, fields: Iterable[str] = ()) -> str:
    """A library message in the jobs page's words: a path in the data folder as the path the
    form takes, and a command-line flag as the form field it stands for (``--method gpdm`` ->
    ``method gpdm``, ``--frames`` -> ``frames``, for the names in ``fields``), or, for a flag
    the form has no field for, what to do instead."""
    fields = set(fields)
    root = str(Path(data_dir).resolve())
    message = message.replace(root + "/", "").replace(root, ".")
    for phrase, instead in _PHRASES:
        message = message.replace(phrase, instead)

    def field(match: re.Match) -> str:
        key = match.group(1).replace("-", "_")
        return key if key in fields else match.group(0)
    return _FLAG.sub(field, message)


def _check_suffix(value: str, suffix: str) -> None:
    if not value.endswith(suffix):
        raise JobParamError([("out", f"{value!r} must end with {suffix}")])


def job_kinds(data_dir: Path, registry: Registry | None = None,
              api_url: str = "") -> dict[str, JobKind]:
    """The job kinds the API offers, bound to the data folder (and its run registry).

    ``api_url`` is the REST server's address (``http://127.0.0.1:8000/``): results carry
    absolute links to it, so a link shown in the 3D scene (another port) still downloads."""
    data_dir = Path(data_dir).resolve()
    registry = registry if registry is not None else Registry(data_dir)

    def link(path: str) -> str:
        return api_url.rstrip("/") + path

    # -- render -----------------------------------------------------------------------------
    def resolve_render(p: RenderParams, taken: Taken) -> RenderParams:
        _check_mocap(data_dir, [p.mocap], "mocap")
        _check_frames(data_dir, [p.mocap], p.frames, p.fps)
        if not p.out:
            stem = Path(p.mocap).stem + (f"-{p.frames.replace(':', '-')}" if p.frames else "")
            p.out = free_name(data_dir, "bundles", stem, "", taken)
        _inside(data_dir, "out", p.out)
        return p

    def run_render(p: RenderParams, report: Report) -> dict:
        path = pipeline.render(data_dir, p.mocap, p.out, p.frames, p.fps, p.seed,
                               progress=pipeline.reporter(report, "rendering"))
        return {"bundle": path.relative_to(data_dir).as_posix()}

    # -- train ------------------------------------------------------------------------------
    def resolve_train(p: TrainParams, taken: Taken) -> TrainParams:
        _check_mocap(data_dir, p.mocap, "mocap")
        _check_distinct(data_dir, p.mocap, "mocap")
        _check_frames(data_dir, p.mocap, p.frames, p.fps)
        if not p.out:
            stem = f"{p.method}-" + "-".join(Path(m).stem for m in p.mocap[:3])
            p.out = free_name(data_dir, "models", stem, MODEL_SUFFIX, taken)
        _check_suffix(p.out, MODEL_SUFFIX)
        _inside(data_dir, "out", p.out)
        return p

    def run_train(p: TrainParams, report: Report) -> dict:
        path = pipeline.train(data_dir, p.mocap, p.out, p.method, p.frames, p.fps,
                              progress=pipeline.reporter(report, "training"))
        return {"model": path.relative_to(data_dir).as_posix()}

    # -- track ------------------------------------------------------------------------------
    def resolve_track(p: TrackParams, taken: Taken) -> TrackParams:
        try:
            bundle_dir = registry.bundle_dir(p.bundle)
        except PathOutsideError as exc:
            raise JobParamError([("bundle", str(exc))], status=403) from None
        except KeyError:
            raise JobParamError([("bundle", f"no capture bundle {p.bundle!r} in the data "
                                            "folder (a folder with video.mp4 and camera.json)")]
                                ) from None
        if p.model:
            if not _inside(data_dir, "model", p.model).is_file():
                raise JobParamError([("model", f"no model file {p.model!r} in the data folder")])
        elif p.method != "truth":
            raise JobParamError([("model", f"method {p.method!r} needs a model file")])
        _check_method(data_dir, p, bundle_dir)
        if not p.out:
            stem = f"{Path(p.bundle).name}-{p.method}-seed{p.seed}"
            p.out = free_name(data_dir, "runs", stem, RUN_SUFFIX, taken)
        _check_suffix(p.out, RUN_SUFFIX)
        _inside(data_dir, "out", p.out)
        return p

    def run_track(p: TrackParams, report: Report) -> dict:
        path = pipeline.track(data_dir, p.bundle, p.model, p.out, p.method, p.particles, p.seed,
                              progress=pipeline.reporter(report, "tracking"))
        return run_result(path)

    def run_result(path: Path) -> dict:
        run_id = registry.id_of(path)
        return {"run": run_id, "file": path.relative_to(data_dir).as_posix(),
                "summary": f"/api/runs/{run_id}", "url": link(f"/?run={run_id}")}

    # -- demo -------------------------------------------------------------------------------
    def run_demo(p: DemoParams, report: Report) -> dict:
        return run_result(data_dir / pipeline.make_demo(data_dir, report, p.particles))

    # -- overlay ----------------------------------------------------------------------------
    def resolve_overlay(p: OverlayParams, _taken: Taken) -> OverlayParams:
        try:
            run = registry.run(p.run)
        except KeyError:
            raise JobParamError([("run", f"unknown run {p.run!r}")]) from None
        except InputError as exc:
            raise JobParamError([("run", f"run {p.run!r} cannot be read: {exc}")]) from None
        if run.bundle_path is None:
            raise JobParamError([("run", f"run {p.run!r} has no capture bundle on disk")])
        return p

    def run_overlay(p: OverlayParams, report: Report) -> dict:
        run = registry.run(p.run)
        video = registry.video(run.bundle_path)
        out = overlay_path(data_dir, p.run)
        out.parent.mkdir(parents=True, exist_ok=True)
        frames = min(run.n_frames, video.n_frames)
        overlay_video(run, video, out, truth=p.truth,
                      progress=lambda done: report(done / frames,
                                                   f"drawing frame {done}/{frames}"))
        download = f"/api/runs/{p.run}/export/overlay.mp4"
        return {"run": p.run, "file": out.relative_to(data_dir).as_posix(),
                "download": download, "url": link(download)}

    # -- convert (an upload's; app.routers.uploads starts it) ---------------------------------
    def resolve_convert(p: ConvertParams, _taken: Taken) -> ConvertParams:
        if not _inside(data_dir, "received", p.received).is_file():
            raise JobParamError([("received", f"no received upload {p.received!r}")])
        _check_suffix(p.out, ".mp4")
        _inside(data_dir, "out", p.out)
        for folder in p.made:
            _inside(data_dir, "made", folder)
        return p

    def run_convert(p: ConvertParams, report: Report) -> dict:
        target = inside(data_dir, p.out)
        folder = target.parent.relative_to(data_dir).as_posix()
        try:
            info = convert_to_mp4(inside(data_dir, p.received), target, p.name, p.overwrite,
                                  p.limit_bytes, progress=convert_progress(report))
        except FileExistsError:
            raise InputError(f"{target.name} appeared in {folder!r} while {p.name} was "
                             "converted; upload it again under another name, or with "
                             "overwrite=true to replace it") from None
        return {"path": p.out, "bytes": target.stat().st_size, "converted_from": p.name,
                "frames": info["frames"], "fps": info["fps"]}

    def release_convert(p: ConvertParams) -> None:
        inside(data_dir, p.received).unlink(missing_ok=True)
        folders.remove_empty([inside(data_dir, f) for f in p.made])

    def words(params: type[BaseModel]) -> Callable[[str], str]:
        return lambda message: web_words(message, data_dir, params.model_fields)

    return {
        "track": JobKind("Track a capture", TrackParams, run_track, resolve_track,
                         lambda p: {"out": inside(data_dir, p.out)}, words(TrackParams)),
        "train": JobKind("Learn a model", TrainParams, run_train, resolve_train,
                         lambda p: {"out": inside(data_dir, p.out)}, words(TrainParams)),
        "render": JobKind("Render a capture", RenderParams, run_render, resolve_render,
                          lambda p: {"out": inside(data_dir, p.out)}, words(RenderParams)),
        "demo": JobKind("Make the demo", DemoParams, run_demo, words=words(DemoParams)),
        "overlay": JobKind("Export the overlay video", OverlayParams, run_overlay,
                           resolve_overlay, lambda p: {"run": overlay_path(data_dir, p.run)},
                           words(OverlayParams)),
        "convert": JobKind("Convert an uploaded video", ConvertParams, run_convert,
                           resolve_convert, lambda p: {"out": inside(data_dir, p.out)},
                           release=release_convert, internal=True, lane=CONVERT_LANE),
    }
