"""``/api/jobs``: background training, rendering, tracking and export jobs."""

from __future__ import annotations

from collections.abc import Callable

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from app.jobs import JobParamError
from app.routers.deps import State

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


class JobIn(BaseModel):
    """A background job: its kind and parameters (``GET /api/jobs/kinds`` has each kind's
    form: its fields, defaults and limits)."""

    model_config = ConfigDict(extra="forbid")
    kind: str = Field(examples=["track"])
    params: dict = Field(default_factory=dict)


@router.get("/kinds")
def job_kinds(state: State) -> dict:
    """Each job kind's form: its title, what it does, and the JSON schema of its parameters
    (fields, types, defaults, limits, help; ``x-choices`` names the listing that suggests
    values). The app's own kinds are not here: ``convert`` (an .avi or .mov upload's
    conversion) is started by ``POST /api/uploads`` and is listed with the jobs."""
    return {kind: spec.form() for kind, spec in state.jobs.public_kinds().items()}


@router.get("")
def list_jobs(state: State) -> list[dict]:
    """Every job, newest first; each copy carries its ``revision`` (raised on every change),
    so a page that also follows ``/api/events`` keeps whichever copy is newer."""
    return state.jobs.snapshots()


@router.post("", status_code=202, responses={
    409: {"description": "an output exists (or a queued job will write it) and the parameters "
                         "do not say overwrite"},
    422: {"description": "a parameter is refused; ``detail`` names it, nothing was started"}})
def start_job(state: State, body: JobIn) -> dict:
    """Check the parameters, then start a training, rendering, tracking or export job in the
    background. A refused parameter answers 422 (409 for an output that exists) before anything
    starts, with ``detail`` as FastAPI's own: ``[{"loc": ["body", "params", field], "msg"}]``.
    These jobs run one at a time, in the order they were started (``state`` ``queued`` until
    their turn); an upload's conversion runs on a worker of its own, beside them."""
    try:
        return state.jobs.snapshot(state.jobs.start(body.kind, body.params).id)
    except JobParamError as exc:
        raise param_error(exc) from None


def param_error(exc: JobParamError) -> HTTPException:
    """The HTTP error of refused job parameters, each located at its field."""
    return HTTPException(exc.status, [
        {"loc": ["body"] + (["kind"] if name == "kind" else ["params", *name.split(".")]),
         "msg": message, "type": "value_error"} for name, message in exc.errors])


def _job_dict(job_id: str, look_up: Callable[[str], dict]) -> dict:
    """``look_up(job_id)`` (a job's copy); an unknown id is a 404."""
    try:
        return look_up(job_id)
    except KeyError:
        raise HTTPException(404, f"unknown job {job_id!r}") from None


@router.get("/{job_id}")
def get_job(state: State, job_id: str) -> dict:
    return _job_dict(job_id, state.jobs.snapshot)


@router.post("/{job_id}/cancel")
def cancel_job(state: State, job_id: str) -> dict:
    """Ask a job to stop at its next progress report."""
    return _job_dict(job_id, state.jobs.cancel)
