"""The app's configuration and its static pages (runs, jobs, annotations, the API)."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse

from app.routers.deps import State

STATIC_DIR = Path(__file__).resolve().parent.parent.parent / "static"

router = APIRouter()


@router.get("/api/config", tags=["app"])
def config(state: State) -> dict:
    """Where the 3D scene is, and the upload limit."""
    return {"scene_url": state.scene_url, "upload_limit_bytes": state.upload_limit_bytes,
            "data_dir": str(state.data_dir)}


@router.get("/", include_in_schema=False)
def index() -> FileResponse:
    return FileResponse(STATIC_DIR / "index.html")


@router.get("/jobs", include_in_schema=False)
def jobs_page() -> FileResponse:
    return FileResponse(STATIC_DIR / "jobs.html")


@router.get("/annotations", include_in_schema=False)
def annotations_page() -> FileResponse:
    return FileResponse(STATIC_DIR / "annotations.html")


@router.get("/api-docs", include_in_schema=False)
def api_page() -> FileResponse:
    """The endpoints, read from /openapi.json by the page itself (works offline, unlike
    FastAPI's /docs, whose Swagger UI loads its scripts from a CDN)."""
    return FileResponse(STATIC_DIR / "api.html")
