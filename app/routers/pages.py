"""The app's configuration and its static pages (runs, jobs, annotations, the API)."""

from __future__ import annotations

from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

from fastapi import APIRouter, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse

from app.routers.deps import State

STATIC_DIR = Path(__file__).resolve().parent.parent.parent / "static"

router = APIRouter()


WILDCARDS = ("0.0.0.0", "::", "[::]")


def reachable(url: str, request: Request) -> str:
    """``url`` with a wildcard host (the app bound to every interface, ``--host 0.0.0.0``)
    replaced by the host the browser reached the app at: no browser can open 0.0.0.0 from
    another machine, and the scene's link pointed there."""
    parts = urlsplit(url)
    if parts.hostname not in {w.strip("[]") for w in WILDCARDS} or not request.url.hostname:
        return url
    host = request.url.hostname
    host = f"[{host}]" if ":" in host else host
    return urlunsplit(parts._replace(netloc=f"{host}:{parts.port}" if parts.port else host))


@router.get("/api/config", tags=["app"])
def config(state: State, request: Request) -> dict:
    """Where the 3D scene is (at the host this request reached), and the upload limit."""
    return {"scene_url": reachable(state.scene_url, request),
            "upload_limit_bytes": state.upload_limit_bytes, "data_dir": str(state.data_dir)}


@router.get("/", include_in_schema=False)
def index() -> FileResponse:
    return FileResponse(STATIC_DIR / "index.html")


@router.get("/jobs", include_in_schema=False)
def jobs_page() -> FileResponse:
    return FileResponse(STATIC_DIR / "jobs.html")


@router.get("/annotations", include_in_schema=False)
def annotations_page() -> FileResponse:
    return FileResponse(STATIC_DIR / "annotations.html")


@router.get("/favicon.ico", include_in_schema=False)
def favicon() -> FileResponse:
    """The app's icon (the pages link it; a browser asks for /favicon.ico on its own, and a 404
    there put an error in the console of every page)."""
    return FileResponse(STATIC_DIR / "favicon.svg", media_type="image/svg+xml")


@router.get("/api-docs", include_in_schema=False)
def api_page() -> FileResponse:
    """The endpoints, read from /openapi.json by the page itself (works offline)."""
    return FileResponse(STATIC_DIR / "api.html")


SWAGGER_UI = "/static/vendor/swagger-ui"
"""Swagger UI's script and style, vendored (static/vendor/swagger-ui/README.md: version,
source, licence): FastAPI's own /docs loads them from a CDN and was blank offline."""


@router.get("/docs", include_in_schema=False)
def swagger_ui() -> HTMLResponse:
    """Swagger UI over /openapi.json, to try requests, from this app's files only (no CDN, no
    online validator badge, the app's icon)."""
    return get_swagger_ui_html(openapi_url="/openapi.json", title="gpdmgraph — Swagger UI",
                               swagger_js_url=f"{SWAGGER_UI}/swagger-ui-bundle.js",
                               swagger_css_url=f"{SWAGGER_UI}/swagger-ui.css",
                               swagger_favicon_url="/static/favicon.svg",
                               swagger_ui_parameters={"validatorUrl": None})


@router.get("/redoc", include_in_schema=False)
def redoc() -> RedirectResponse:
    """FastAPI's ReDoc page loads ReDoc and its fonts from CDNs (blank offline): /docs, which
    does not, says the same."""
    return RedirectResponse("/docs")
