"""Exports: a run's markers CSV and overlay video, and the annotations as CSV or JSON."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from fastapi.responses import FileResponse, PlainTextResponse, Response

from app.exports import markers_csv, overlay_path
from app.jobs import JobParamError
from app.recording import recording_path
from app.routers.deps import Run, State, bundle_of
from app.routers.jobs import param_error

router = APIRouter(prefix="/api", tags=["exports"])


@router.get("/runs/{run_id}/export/markers.csv")
def export_markers(run: Run) -> PlainTextResponse:
    """The tracked (and true) markers per frame, mm, as CSV."""
    return PlainTextResponse(markers_csv(run), media_type="text/csv", headers={
        "Content-Disposition": f'attachment; filename="{run.id}.markers.csv"'})


@router.post("/runs/{run_id}/export/overlay", status_code=202)
def start_overlay(state: State, run: Run, truth: bool = True) -> dict:
    """Start drawing the tracked body (and the truth) over the run's video as H.264 MP4, in the
    background; follow the job at ``/api/jobs/{id}``, then download ``overlay.mp4``."""
    bundle_of(run)
    try:
        return state.jobs.snapshot(state.jobs.start("overlay", {"run": run.id,
                                                                 "truth": truth}).id)
    except JobParamError as exc:
        raise param_error(exc) from None


@router.get("/runs/{run_id}/export/overlay.mp4")
def export_overlay(state: State, run: Run) -> FileResponse:
    """The overlay MP4 made by the last export job of this run (404 until there is one,
    or when the run changed since)."""
    out = overlay_path(state.data_dir, run.id)
    if not out.is_file() or out.stat().st_mtime < run.mtime:
        raise HTTPException(404, f"no overlay video of run {run.id!r} yet: start one with "
                                 f"POST /api/runs/{run.id}/export/overlay")
    return FileResponse(out, media_type="video/mp4", filename=out.name)


@router.get("/runs/{run_id}/export/recording.html")
def export_recording(state: State, run: Run) -> FileResponse:
    """The offline recording of the run's 3D scene (one HTML page, made from the scene's Coach
    tab; 404 until there is one, or when the run changed since)."""
    out = recording_path(state.data_dir, run.id)
    if not out.is_file() or out.stat().st_mtime < run.mtime:
        raise HTTPException(404, f"no recording of run {run.id!r} yet: make one in the "
                                 "3D scene's Coach tab")
    return FileResponse(out, media_type="text/html", filename=out.name)


@router.get("/exports/annotations.csv")
def export_annotations_csv(state: State, run: str | None = None) -> PlainTextResponse:
    return PlainTextResponse(state.store.to_csv(run), media_type="text/csv", headers={
        "Content-Disposition": 'attachment; filename="annotations.csv"'})


@router.get("/exports/annotations.json")
def export_annotations_json(state: State, run: str | None = None) -> Response:
    return Response(state.store.to_json(run), media_type="application/json", headers={
        "Content-Disposition": 'attachment; filename="annotations.json"'})
