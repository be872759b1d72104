"""What every router depends on: the app state, a run by id, frames of a capture bundle."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import cv2
import numpy as np
from fastapi import Depends, HTTPException, Request, Response

from app.events import EventHub
from app.jobs import JobManager
from app.runs import PathOutsideError, Registry, RunData
from app.security import SitePolicy
from app.store import AnnotationStore
from gpdmgraph.errors import InputError


@dataclass
class AppState:
    """Everything the API serves; one per process."""

    data_dir: Path
    registry: Registry
    store: AnnotationStore
    jobs: JobManager
    scene_url: str = ""
    upload_limit_bytes: int = 200 * 1024 * 1024
    events: EventHub = field(default_factory=EventHub)
    """Where annotations, runs and jobs changes are published (``/api/events`` streams them)."""
    site: SitePolicy = field(default_factory=SitePolicy)
    """Which Host and Origin headers are the app's own (app.security)."""


def get_state(request: Request) -> AppState:
    """The state of the app that received ``request`` (set by :func:`app.api.create_app`)."""
    return request.app.state.gpdmgraph


State = Annotated[AppState, Depends(get_state)]


def load_run(state: AppState, run_id: str) -> RunData:
    """A run by id: 404 when unknown, 422 when its file cannot be read."""
    try:
        return state.registry.run(run_id)
    except KeyError:
        raise HTTPException(404, f"unknown run {run_id!r}") from None
    except InputError as exc:
        raise HTTPException(422, f"run {run_id!r} cannot be read: {exc}") from None


def run_from_path(run_id: str, state: State) -> RunData:
    """The run named by the ``{run_id}`` path parameter."""
    return load_run(state, run_id)


Run = Annotated[RunData, Depends(run_from_path)]


def bundle_of(run: RunData) -> Path:
    """The run's capture bundle folder; 404 when it is not on disk."""
    if run.bundle_path is None:
        raise HTTPException(404, f"run {run.id!r} has no capture bundle on disk")
    return run.bundle_path


def frame_response(state: AppState, folder: Path, t: int, fmt: str) -> Response:
    """Video frame t (0-based, by index) of the bundle in ``folder`` as JPEG or PNG."""
    try:
        data = state.registry.video(folder).jpeg(t)
    except IndexError as exc:
        raise HTTPException(422, str(exc)) from None
    except PathOutsideError:
        raise  # 403 (app.api's handler)
    except InputError as exc:
        raise HTTPException(422, f"capture bundle cannot be read: {exc}") from None
    if fmt == "png":
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        data = cv2.imencode(".png", image)[1].tobytes()
        return Response(data, media_type="image/png")
    return Response(data, media_type="image/jpeg")
