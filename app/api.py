"""The REST API (FastAPI; OpenAPI at ``/openapi.json``) and the static pages.

Runs, models and capture bundles are read from the data folder; annotations live in SQLite;
jobs run in the background. Unknown ids answer 404, malformed or out-of-range requests 400 or
422, a path outside the data folder 403, an upload over the size limit 413, each with a
``detail`` message. Video frames are served by index, never by playback time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from fastapi import FastAPI, HTTPException, Query, Request, UploadFile
from fastapi.responses import FileResponse, JSONResponse, PlainTextResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field

from app.exports import markers_csv, overlay_path
from app.jobs import JobManager
from app.runs import PathOutsideError, Registry, RunData, inside
from app.store import MAX_LABEL, MAX_NOTE, AnnotationError, AnnotationStore
from gpdmgraph.atomic import atomic_path
from gpdmgraph.errors import InputError

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"
UPLOAD_KINDS = {"video": (".mp4", ".avi", ".mov"), "mocap": (".amc", ".asf", ".bvh"),
                "camera": (".json",), "image": (".png", ".jpg")}


@dataclass
class AppState:
    """Everything the API serves; one per process."""

    data_dir: Path
    registry: Registry
    store: AnnotationStore
    jobs: JobManager
    scene_url: str = ""
    upload_limit_bytes: int = 200 * 1024 * 1024


class AnnotationIn(BaseModel):
    """A new annotation: frame (0-based) or frame range of a run, with a label and a note."""

    model_config = ConfigDict(extra="forbid")
    run: str = Field(min_length=1, description="run id")
    frame: int = Field(ge=0, description="first frame, 0-based")
    frame_end: int | None = Field(None, ge=0, description="last frame of a range (inclusive)")
    label: str = Field(min_length=1, max_length=MAX_LABEL, examples=["tracking lost"])
    note: str = Field("", max_length=MAX_NOTE)


class AnnotationPatch(BaseModel):
    """Fields to change on an annotation (all optional; the run cannot change)."""

    model_config = ConfigDict(extra="forbid")
    frame: int | None = Field(None, ge=0)
    frame_end: int | None = Field(None, ge=0)
    label: str | None = Field(None, min_length=1, max_length=MAX_LABEL)
    note: str | None = Field(None, max_length=MAX_NOTE)


class JobIn(BaseModel):
    """A background job: its kind and parameters (see ``GET /api/jobs/kinds``)."""

    model_config = ConfigDict(extra="forbid")
    kind: str = Field(examples=["track"])
    params: dict = Field(default_factory=dict)


def create_app(state: AppState) -> FastAPI:
    """The FastAPI application over ``state``."""
    app = FastAPI(title="gpdmgraph", version="1",
                  description="Scrub, inspect, step through, compare and annotate tracking runs.")
    app.state.gpdmgraph = state

    @app.exception_handler(PathOutsideError)
    async def _outside(_: Request, exc: PathOutsideError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=403)

    def get_run(run_id: str) -> RunData:
        try:
            return state.registry.run(run_id)
        except KeyError:
            raise HTTPException(404, f"unknown run {run_id!r}") from None
        except InputError as exc:
            raise HTTPException(422, f"run {run_id!r} cannot be read: {exc}") from None

    # -- runs ---------------------------------------------------------------------------------

    @app.get("/api/config", tags=["app"])
    def config() -> dict:
        """Where the 3D scene is, and the upload limit."""
        return {"scene_url": state.scene_url, "upload_limit_bytes": state.upload_limit_bytes,
                "data_dir": str(state.data_dir)}

    @app.get("/api/runs", tags=["runs"])
    def list_runs() -> list[dict]:
        """Every run under the data folder (id, method, frames, mean error, ...)."""
        return state.registry.runs()

    @app.get("/api/runs/{run_id}", tags=["runs"])
    def run_summary(run_id: str) -> dict:
        """One run's summary, with its per-frame error and ESS for plots."""
        run = get_run(run_id)
        out = run.summary()
        out["error_mm_per_frame"] = None if run.error_mm is None else run.error_mm.tolist()
        out["ess_per_frame"] = run.arrays["ess"].tolist()
        return out

    @app.get("/api/runs/{run_id}/frames/{t}", tags=["runs"])
    def run_frame(run_id: str, t: int, particles: bool = False) -> dict:
        """Frame t (0-based): estimate, truth, error, particles per space, jumps (and with
        ``particles=true`` every particle's space, latent point and weight)."""
        run = get_run(run_id)
        try:
            return run.frame(t, particles=particles)
        except IndexError as exc:
            raise HTTPException(422, str(exc)) from None

    @app.get("/api/runs/{run_id}/video/{t}", tags=["runs"])
    def run_video_frame(run_id: str, t: int, format: Literal["jpeg", "png"] = "jpeg"):
        """Video frame t (0-based, by index) of the run's capture bundle."""
        run = get_run(run_id)
        if run.bundle_path is None:
            raise HTTPException(404, f"run {run_id!r} has no capture bundle on disk")
        return _frame_response(state, run.bundle_path, t, format)

    @app.get("/api/runs/{run_id}/export/markers.csv", tags=["exports"])
    def export_markers(run_id: str) -> PlainTextResponse:
        """The tracked (and true) markers per frame, mm, as CSV."""
        run = get_run(run_id)
        return PlainTextResponse(markers_csv(run), media_type="text/csv", headers={
            "Content-Disposition": f'attachment; filename="{run_id}.markers.csv"'})

    @app.post("/api/runs/{run_id}/export/overlay", status_code=202, tags=["exports"])
    def start_overlay(run_id: str, truth: bool = True) -> dict:
        """Start drawing the tracked body (and the truth) over the run's video as MP4, in the
        background; follow the job at ``/api/jobs/{id}``, then download ``overlay.mp4``."""
        run = get_run(run_id)
        if run.bundle_path is None:
            raise HTTPException(404, f"run {run_id!r} has no capture bundle on disk")
        return state.jobs.start("overlay", {"run": run_id, "truth": truth}).to_dict()

    @app.get("/api/runs/{run_id}/export/overlay.mp4", tags=["exports"])
    def export_overlay(run_id: str) -> FileResponse:
        """The overlay MP4 made by the last export job of this run (404 until there is one,
        or when the run changed since)."""
        run = get_run(run_id)
        out = overlay_path(state.data_dir, run_id)
        if not out.is_file() or out.stat().st_mtime < run.mtime:
            raise HTTPException(404, f"no overlay video of run {run_id!r} yet: start one with "
                                     f"POST /api/runs/{run_id}/export/overlay")
        return FileResponse(out, media_type="video/mp4", filename=out.name)

    # -- models and bundles -----------------------------------------------------------------

    @app.get("/api/models", tags=["models"])
    def list_models() -> list[dict]:
        """Model files (``*.gpdmgraph.npz``) under the data folder."""
        return state.registry.models()

    @app.get("/api/bundles", tags=["bundles"])
    def list_bundles() -> list[dict]:
        """Capture bundles (folders with video.mp4 and camera.json) under the data folder."""
        return state.registry.bundles()

    @app.get("/api/bundles/{bundle_id:path}/frames/{t}", tags=["bundles"])
    def bundle_frame(bundle_id: str, t: int, format: Literal["jpeg", "png"] = "jpeg"):
        """Video frame t (0-based, by index) of a capture bundle, as JPEG or PNG."""
        try:
            folder = state.registry.bundle_dir(bundle_id)
        except KeyError:
            raise HTTPException(404, f"unknown capture bundle {bundle_id!r}") from None
        return _frame_response(state, folder, t, format)

    # -- jobs -------------------------------------------------------------------------------

    @app.get("/api/jobs/kinds", tags=["jobs"])
    def job_kinds() -> dict:
        """The job kinds and what each one's parameters are."""
        return {kind: (fn.__doc__ or "").strip() for kind, fn in state.jobs.kinds.items()}

    @app.get("/api/jobs", tags=["jobs"])
    def list_jobs() -> list[dict]:
        return [job.to_dict() for job in state.jobs.list()]

    @app.post("/api/jobs", status_code=202, tags=["jobs"])
    def start_job(body: JobIn) -> dict:
        """Start a training, rendering or tracking job in the background."""
        try:
            return state.jobs.start(body.kind, body.params).to_dict()
        except KeyError as exc:
            raise HTTPException(422, str(exc.args[0])) from None

    @app.get("/api/jobs/{job_id}", tags=["jobs"])
    def get_job(job_id: str) -> dict:
        try:
            return state.jobs.get(job_id).to_dict()
        except KeyError:
            raise HTTPException(404, f"unknown job {job_id!r}") from None

    @app.post("/api/jobs/{job_id}/cancel", tags=["jobs"])
    def cancel_job(job_id: str) -> dict:
        """Ask a job to stop at its next progress report."""
        try:
            return state.jobs.cancel(job_id).to_dict()
        except KeyError:
            raise HTTPException(404, f"unknown job {job_id!r}") from None

    # -- annotations ------------------------------------------------------------------------

    def check_frames(run: RunData, frame: int, frame_end: int | None) -> None:
        last = run.n_frames - 1
        for name, value in (("frame", frame), ("frame_end", frame_end)):
            if value is not None and value > last:
                raise HTTPException(422, f"field {name!r}: frame {value} is outside 0..{last} "
                                         f"of run {run.id!r}")
        if frame_end is not None and frame_end < frame:
            raise HTTPException(422, "field 'frame_end' must be >= 'frame'")

    @app.get("/api/annotations", tags=["annotations"])
    def list_annotations(run: str | None = Query(None, description="only this run")) -> list:
        return [a.to_dict() for a in state.store.list(run)]

    @app.post("/api/annotations", status_code=201, tags=["annotations"])
    def add_annotation(body: AnnotationIn) -> dict:
        """Mark a frame or a frame range of a run with a label and a note."""
        run = get_run(body.run)
        check_frames(run, body.frame, body.frame_end)
        try:
            return state.store.add(body.model_dump()).to_dict()
        except AnnotationError as exc:
            raise HTTPException(422, str(exc)) from None

    @app.get("/api/annotations/{annotation_id}", tags=["annotations"])
    def get_annotation(annotation_id: int) -> dict:
        item = state.store.get(annotation_id)
        if item is None:
            raise HTTPException(404, f"unknown annotation {annotation_id}")
        return item.to_dict()

    @app.patch("/api/annotations/{annotation_id}", tags=["annotations"])
    def patch_annotation(annotation_id: int, body: AnnotationPatch) -> dict:
        fields = body.model_dump(exclude_unset=True)
        current = state.store.get(annotation_id)
        if current is None:
            raise HTTPException(404, f"unknown annotation {annotation_id}")
        if "frame" in fields and fields["frame"] is None:
            raise HTTPException(422, "field 'frame' cannot be null")
        if "label" in fields and fields["label"] is None:
            raise HTTPException(422, "field 'label' cannot be null")
        try:
            run = state.registry.run(current.run)
        except (KeyError, InputError):
            run = None
        if run is not None:
            check_frames(run, fields.get("frame", current.frame),
                         fields.get("frame_end", current.frame_end))
        try:
            item = state.store.update(annotation_id, fields)
        except AnnotationError as exc:
            raise HTTPException(422, str(exc)) from None
        if item is None:
            raise HTTPException(404, f"unknown annotation {annotation_id}")
        return item.to_dict()

    @app.delete("/api/annotations/{annotation_id}", status_code=204, tags=["annotations"])
    def delete_annotation(annotation_id: int) -> Response:
        if not state.store.delete(annotation_id):
            raise HTTPException(404, f"unknown annotation {annotation_id}")
        return Response(status_code=204)

    @app.get("/api/exports/annotations.csv", tags=["exports"])
    def export_annotations_csv(run: str | None = None) -> PlainTextResponse:
        return PlainTextResponse(state.store.to_csv(run), media_type="text/csv", headers={
            "Content-Disposition": 'attachment; filename="annotations.csv"'})

    @app.get("/api/exports/annotations.json", tags=["exports"])
    def export_annotations_json(run: str | None = None) -> Response:
        return Response(state.store.to_json(run), media_type="application/json", headers={
            "Content-Disposition": 'attachment; filename="annotations.json"'})

    # -- uploads ----------------------------------------------------------------------------

    @app.post("/api/uploads", status_code=201, tags=["uploads"])
    async def upload(request: Request, file: UploadFile,
                     dest: str = Query(..., description="folder inside the data folder"),
                     kind: Literal["video", "mocap", "camera", "image"] = "video") -> dict:
        """Store a file (a capture bundle's video, a mocap file, ...) in a folder of the data
        folder; refused with 413 over the size limit (nothing is kept then)."""
        limit = state.upload_limit_bytes
        declared = request.headers.get("content-length")
        if declared is not None and declared.isdigit() and int(declared) > limit + 64 * 1024:
            raise HTTPException(413, f"upload is larger than the limit of {limit} bytes")
        name = Path(file.filename or "").name
        if not name or not name.lower().endswith(UPLOAD_KINDS[kind]):
            allowed = "|*".join(UPLOAD_KINDS[kind])
            raise HTTPException(400, f"a {kind} upload must be named *{allowed}, got "
                                     f"{file.filename!r}")
        folder = inside(state.data_dir, dest)
        target = inside(state.data_dir, folder / name)
        folder.mkdir(parents=True, exist_ok=True)
        size = 0
        with atomic_path(target) as tmp, open(tmp, "wb") as handle:
            while chunk := await file.read(1 << 20):
                size += len(chunk)
                if size > limit:
                    raise HTTPException(413, f"upload is larger than the limit of {limit} "
                                             "bytes")
                handle.write(chunk)
        return {"path": target.relative_to(state.data_dir).as_posix(), "bytes": size}

    # -- pages ------------------------------------------------------------------------------

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC_DIR / "index.html")

    @app.get("/jobs", include_in_schema=False)
    def jobs_page() -> FileResponse:
        return FileResponse(STATIC_DIR / "jobs.html")

    @app.get("/annotations", include_in_schema=False)
    def annotations_page() -> FileResponse:
        return FileResponse(STATIC_DIR / "annotations.html")

    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    return app


def _frame_response(state: AppState, folder: Path, t: int, fmt: str) -> Response:
    try:
        video = state.registry.video(folder)
        data = video.jpeg(t)
    except IndexError as exc:
        raise HTTPException(422, str(exc)) from None
    except InputError as exc:
        raise HTTPException(422, f"capture bundle cannot be read: {exc}") from None
    if fmt == "png":
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        data = cv2.imencode(".png", image)[1].tobytes()
        return Response(data, media_type="image/png")
    return Response(data, media_type="image/jpeg")
