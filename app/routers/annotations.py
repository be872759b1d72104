"""``/api/annotations``: frames and frame ranges of runs marked with a label and a note."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Query, Response
from pydantic import BaseModel, ConfigDict, Field

from app.routers.deps import State, load_run
from app.runs import RunData
from app.store import MAX_ID, MAX_LABEL, MAX_NOTE, AnnotationError
from gpdmgraph.errors import InputError

router = APIRouter(prefix="/api/annotations", tags=["annotations"])


class AnnotationIn(BaseModel):
    """A new annotation: frame (0-based) or frame range of a run, with a label and a note."""

    model_config = ConfigDict(extra="forbid")
    run: str = Field(min_length=1, max_length=MAX_ID, description="run id")
    frame: int = Field(ge=0, strict=True, description="first frame, 0-based (true is not a frame)")
    frame_end: int | None = Field(None, ge=0, strict=True,
                                  description="last frame of a range (inclusive)")
    label: str = Field(min_length=1, max_length=MAX_LABEL, examples=["tracking lost"])
    note: str = Field("", max_length=MAX_NOTE)


class AnnotationPatch(BaseModel):
    """Fields to change on an annotation (all optional; the run cannot change)."""

    model_config = ConfigDict(extra="forbid")
    frame: int | None = Field(None, ge=0, strict=True)
    frame_end: int | None = Field(None, ge=0, strict=True)
    label: str | None = Field(None, min_length=1, max_length=MAX_LABEL)
    note: str | None = Field(None, max_length=MAX_NOTE)


def check_frames(run: RunData, frame: int, frame_end: int | None) -> None:
    """422 unless ``frame`` (and ``frame_end``) are frames of ``run``, in order."""
    last = run.n_frames - 1
    for name, value in (("frame", frame), ("frame_end", frame_end)):
        if value is not None and value > last:
            raise HTTPException(422, f"field {name!r}: frame {value} is outside 0..{last} "
                                     f"of run {run.id!r}")
    if frame_end is not None and frame_end < frame:
        raise HTTPException(422, "field 'frame_end' must be >= 'frame'")


@router.get("")
def list_annotations(state: State,
                     run: str | None = Query(None, description="only this run")) -> list:
    return [a.to_dict() for a in state.store.list(run)]


@router.post("", status_code=201)
def add_annotation(state: State, body: AnnotationIn) -> dict:
    """Mark a frame or a frame range of a run with a label and a note."""
    run = load_run(state, body.run)
    check_frames(run, body.frame, body.frame_end)
    try:
        return state.store.add(body.model_dump()).to_dict()
    except AnnotationError as exc:
        raise HTTPException(422, str(exc)) from None


@router.get("/{annotation_id}")
def get_annotation(state: State, annotation_id: int) -> dict:
    item = state.store.get(annotation_id)
    if item is None:
        raise HTTPException(404, f"unknown annotation {annotation_id}")
    return item.to_dict()


@router.patch("/{annotation_id}")
def patch_annotation(state: State, annotation_id: int, body: AnnotationPatch) -> dict:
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


@router.delete("/{annotation_id}", status_code=204)
def delete_annotation(state: State, annotation_id: int) -> Response:
    if not state.store.delete(annotation_id):
        raise HTTPException(404, f"unknown annotation {annotation_id}")
    return Response(status_code=204)
