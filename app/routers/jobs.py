"""``/api/jobs``: background training, rendering, tracking and export jobs."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from app.routers.deps import State

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


class JobIn(BaseModel):
    """A background job: its kind and parameters (see ``GET /api/jobs/kinds``)."""

    model_config = ConfigDict(extra="forbid")
    kind: str = Field(examples=["track"])
    params: dict = Field(default_factory=dict)


@router.get("/kinds")
def job_kinds(state: State) -> dict:
    """The job kinds and what each one's parameters are."""
    return {kind: (fn.__doc__ or "").strip() for kind, fn in state.jobs.kinds.items()}


@router.get("")
def list_jobs(state: State) -> list[dict]:
    return [job.to_dict() for job in state.jobs.list()]


@router.post("", status_code=202)
def start_job(state: State, body: JobIn) -> dict:
    """Start a training, rendering or tracking job in the background."""
    try:
        return state.jobs.start(body.kind, body.params).to_dict()
    except KeyError as exc:
        raise HTTPException(422, str(exc.args[0])) from None


@router.get("/{job_id}")
def get_job(state: State, job_id: str) -> dict:
    try:
        return state.jobs.get(job_id).to_dict()
    except KeyError:
        raise HTTPException(404, f"unknown job {job_id!r}") from None


@router.post("/{job_id}/cancel")
def cancel_job(state: State, job_id: str) -> dict:
    """Ask a job to stop at its next progress report."""
    try:
        return state.jobs.cancel(job_id).to_dict()
    except KeyError:
        raise HTTPException(404, f"unknown job {job_id!r}") from None
