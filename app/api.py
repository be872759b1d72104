"""The REST API (FastAPI; OpenAPI at ``/openapi.json``) and the static pages.

Runs, models and capture bundles are read from the data folder; annotations live in SQLite;
jobs run in the background. Unknown ids answer 404, malformed or out-of-range requests 400 or
422, a path outside the data folder 403, an upload over the size limit 413 (and any other
request body over :data:`MAX_BODY_BYTES`), each with a ``detail`` message. Video frames are
served by index, never by playback time.

The routes live in :mod:`app.routers`, one router per resource; this module builds the
application from them. App-wide concerns (exception handlers, middleware) belong here.
"""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles

from app.routers import annotations, catalog, events, exports, jobs, pages, runs, uploads
from app.routers.deps import AppState
from app.routers.pages import STATIC_DIR
from app.runs import PathOutsideError
from app.security import BodyLimit, SiteGuard, json_safe
from gpdmgraph.errors import InputError

__all__ = ["AppState", "create_app"]

_LOOSE = {bytes: lambda b: b.decode("utf-8", "backslashreplace")}
MAX_BODY_BYTES = 1024 * 1024
"""Largest request body outside uploads (annotations and job parameters are a few kB)."""

ROUTERS = (pages.router, runs.router, catalog.router, jobs.router, annotations.router,
           exports.router, uploads.router, events.router)


def create_app(state: AppState) -> FastAPI:
    """The FastAPI application over ``state``."""
    app = FastAPI(title="gpdmgraph", version="1",
                  description="Scrub, inspect, step through, compare and annotate tracking runs.",
                  docs_url=None, redoc_url=None)  # app.routers.pages serves /docs offline
    app.state.gpdmgraph = state

    @app.exception_handler(PathOutsideError)
    async def _outside(_: Request, exc: PathOutsideError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=403)

    @app.exception_handler(InputError)
    async def _bad_input(_: Request, exc: InputError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=422)

    @app.exception_handler(RequestValidationError)
    async def _invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        # The default handler echoes the input, and a NaN or a lone surrogate in it made the
        # 422 itself fail as a 500; echo a copy strict JSON can encode.
        return JSONResponse({"detail": json_safe(jsonable_encoder(exc.errors(),
                                                                  custom_encoder=_LOOSE))},
                            status_code=422)

    app.add_middleware(BodyLimit, limit=MAX_BODY_BYTES, exempt=("/api/uploads",))
    app.add_middleware(SiteGuard, policy=state.site)  # added last: runs first

    for router in ROUTERS:
        app.include_router(router)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    return app
