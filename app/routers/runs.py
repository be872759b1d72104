"""``/api/runs``: the tracking runs, their summaries, frames and video frames."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, HTTPException

from app.routers.deps import Run, State, bundle_of, frame_response

router = APIRouter(prefix="/api/runs", tags=["runs"])


@router.get("")
def list_runs(state: State) -> list[dict]:
    """Every run under the data folder (id, method, frames, mean error, ...)."""
    return state.registry.runs()


@router.get("/{run_id}")
def run_summary(run: Run) -> dict:
    """One run's summary, with its per-frame error and ESS for plots."""
    out = run.summary()
    out["error_mm_per_frame"] = None if run.error_mm is None else run.error_mm.tolist()
    out["ess_per_frame"] = run.arrays["ess"].tolist()
    return out


@router.get("/{run_id}/frames/{t}")
def run_frame(run: Run, t: int, particles: bool = False) -> dict:
    """Frame t (0-based): estimate, truth, error, particles per space, jumps (and with
    ``particles=true`` every particle's space, latent point and weight)."""
    try:
        return run.frame(t, particles=particles)
    except IndexError as exc:
        raise HTTPException(422, str(exc)) from None


@router.get("/{run_id}/video/{t}")
def run_video_frame(state: State, run: Run, t: int,
                    format: Literal["jpeg", "png"] = "jpeg"):
    """Video frame t (0-based, by index) of the run's capture bundle."""
    return frame_response(state, bundle_of(run), t, format)
