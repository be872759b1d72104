"""``/api/models``, ``/api/bundles``, ``/api/mocap``: what the data folder (and the package)
holds to learn from and to track."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, HTTPException

from app.routers.deps import State, frame_response

router = APIRouter(prefix="/api")


@router.get("/models", tags=["models"])
def list_models(state: State) -> list[dict]:
    """Model files (``*.gpdmgraph.npz``) under the data folder."""
    return state.registry.models()


@router.get("/mocap", tags=["models"])
def list_mocap(state: State) -> list[dict]:
    """Motions to learn from or render: the bundled ones by name, then mocap files (.amc,
    .bvh) in the data folder by path."""
    return state.registry.mocap()


@router.get("/bundles", tags=["bundles"])
def list_bundles(state: State) -> list[dict]:
    """Capture bundles (folders with video.mp4 and camera.json) under the data folder."""
    return state.registry.bundles()


@router.get("/bundles/{bundle_id:path}/frames/{t}", tags=["bundles"])
def bundle_frame(state: State, bundle_id: str, t: int,
                 format: Literal["jpeg", "png"] = "jpeg"):
    """Video frame t (0-based, by index) of a capture bundle, as JPEG or PNG."""
    try:
        folder = state.registry.bundle_dir(bundle_id)
    except KeyError:
        raise HTTPException(404, f"unknown capture bundle {bundle_id!r}") from None
    return frame_response(state, folder, t, format)
