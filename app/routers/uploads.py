"""``/api/uploads``: files (videos, mocap, camera JSON, images) stored in the data folder.

A video uploaded as ``.avi`` or ``.mov`` is stored as ``.mp4`` (:mod:`app.convert`), the only
video a capture bundle reads; the original is not kept. The request only receives the file and
reads its first frame; the conversion is a background job (kind ``convert``, on the jobs page
and in ``/api/jobs`` like the others), so a long video does not hold the request for minutes."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Request, UploadFile
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from app import folders
from app.convert import CONVERTED, ConvertError, probe
from app.guard import OutputGuard
from app.jobs import JobParamError
from app.routers.deps import State
from app.runs import inside
from app.upload_check import check
from gpdmgraph.atomic import atomic_path
from gpdmgraph.errors import InputError

router = APIRouter(prefix="/api/uploads", tags=["uploads"])

UPLOAD_KINDS = {"video": (".mp4", ".avi", ".mov"), "mocap": (".amc", ".asf", ".bvh"),
                "camera": (".json",), "image": (".png", ".jpg")}


CONVERTING = {
    "description": "an .avi or .mov video, received: its conversion to .mp4 is a background "
                   "job, on a worker of its own (it does not wait behind a learning or "
                   "tracking job; conversions run one at a time), and this is the job (as "
                   "``POST /api/jobs`` answers: ``id``, ``kind`` ``convert``, ``state``, "
                   "``progress``, ``params.out`` the .mp4 to come; "
                   "``Location`` is ``/api/jobs/{id}``). When it is ``done`` its ``result`` is "
                   "``path``, ``bytes``, ``converted_from``, ``frames``, ``fps``; a video that "
                   "fails converting ends ``failed`` with ``error`` saying why and how to "
                   "convert it by hand. The .mp4 appears whole when the job is done, never "
                   "before; a failed or cancelled job leaves nothing (``params.made``, the "
                   "folders the upload made, go too when nothing else is in them).",
    "content": {"application/json": {"example": {
        "id": "3f2a9c1d0b4e", "kind": "convert", "state": "queued", "progress": 0.0,
        "params": {"received": "mine/.upload-k2j4.avi", "name": "clip.avi",
                   "out": "mine/clip.mp4", "overwrite": False, "limit_bytes": 209715200,
                   "made": ["mine"]},
        "message": "", "result": None, "error": None, "created": 1766620800.0,
        "finished": None, "revision": 1}}}}


@router.post("", status_code=201, responses={
    201: {"description": "stored: ``path`` (in the data folder) and ``bytes``"},
    202: CONVERTING,
    409: {"description": "a file of that name exists (and not ``overwrite``), is in use, or "
                         "a queued conversion will write it"},
    413: {"description": "over the upload limit; nothing is kept, not even the folder"},
    422: {"description": "not what it says, ``detail`` naming the file and what is wrong: a "
                         "video OpenCV cannot read (no frame, no frame rate), a camera file "
                         "a capture bundle cannot use (not JSON, a key missing or malformed), "
                         "a mocap file its parser refuses (file and line), an .amc whose "
                         "skeleton (.asf) is not in its folder, an image that is no PNG or "
                         "JPEG OpenCV decodes, or larger than a camera's"}})
async def upload(state: State, request: Request, file: UploadFile,
                 dest: str = Query(..., description="folder inside the data folder"),
                 kind: Literal["video", "mocap", "camera", "image"] = "video",
                 overwrite: bool = Query(False, description="replace a file of that name "
                                                            "(never one in use)")) -> dict:
    """Store a file (a capture bundle's video, a mocap file, ...) in a folder of the data
    folder (201); refused with 413 over the size limit, with 409 when a file of that name
    exists and ``overwrite`` is not set, or when the file is in use (the annotation database,
    a bundle or model of a run), overwrite or not. A video named
    ``.avi`` or ``.mov`` becomes ``.mp4`` of the same name, frame for frame at its frame rate,
    in a background job: the answer is 202 with the job (follow it at ``/api/jobs/{id}`` or
    ``/api/events``, cancel it at ``/api/jobs/{id}/cancel``). The content is checked before
    it is kept (:mod:`app.upload_check`): a video whose first frame OpenCV cannot read, a
    camera file a bundle cannot use, a mocap file its parser refuses, an .amc uploaded before
    its .asf or an image OpenCV cannot decode is refused with 422. A refused upload leaves the data
    folder as it was: no file, and none of the folders it made for ``dest`` (nor does a failed
    or cancelled conversion)."""
    limit = state.upload_limit_bytes
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit + 64 * 1024:
        raise HTTPException(413, f"upload is larger than the limit of {limit} bytes")
    name = Path(file.filename or "").name
    if not name or not name.lower().endswith(UPLOAD_KINDS[kind]):
        allowed = "|*".join(UPLOAD_KINDS[kind])
        raise HTTPException(400, f"a {kind} upload must be named *{allowed}, got "
                                 f"{file.filename!r}")
    convert = kind == "video" and name.lower().endswith(CONVERTED)
    original, name = name, (Path(name).stem + ".mp4" if convert else name)
    folder = inside(state.data_dir, dest)
    target = inside(state.data_dir, folder / name)
    blocker = next((p for p in (folder, *folder.parents) if p.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise HTTPException(409, f"dest {dest[:80]!r}: {blocker.name} is a file, not a folder")
    why = OutputGuard(state.data_dir, state.registry, state.store.path).reason(target)
    if why is not None:  # never replace the database or a file a run's bundle or model is
        raise HTTPException(409, f"{name} {why}; upload it under another name or folder")
    exists = HTTPException(409, f"{name} exists in {dest[:80]!r}; upload it under another "
                                "name, or set overwrite=true to replace it")
    if target.is_dir():
        raise HTTPException(409, f"{name} is a folder in {dest[:80]!r}, not a file")
    if state.jobs.will_write(target):  # even with overwrite: the job would replace it
        raise HTTPException(409, f"{name} in {dest[:80]!r} will be written by a queued job (an "
                                 "upload's conversion); upload it under another name, or "
                                 "cancel that job")
    if target.exists() and not overwrite:
        raise exists
    if convert:
        return await _converted(file, folder, target, original, overwrite, limit, state, exists)
    size = 0
    try:  # a refusal from here on (too large, cut short, not what it says) leaves no file and
        # no folder it made
        with folders.making(folder), atomic_path(target, replace=overwrite) as tmp:
            with open(tmp, "wb") as handle:
                size = await _receive(file, handle, limit)
            await run_in_threadpool(check, kind, tmp, target, state.data_dir)
    except InputError as exc:
        raise HTTPException(422, str(exc)) from None
    except FileExistsError:  # another upload of that name finished first: it stays
        raise exists from None
    return {"path": target.relative_to(state.data_dir).as_posix(), "bytes": size}


async def _receive(file: UploadFile, handle, limit: int) -> int:
    """Copy the upload into ``handle``; 413 once it passes ``limit`` bytes."""
    size = 0
    while chunk := await file.read(1 << 20):
        size += len(chunk)
        if size > limit:
            raise HTTPException(413, f"upload is larger than the limit of {limit} bytes")
        handle.write(chunk)
    return size


async def _converted(file: UploadFile, folder: Path, target: Path, original: str,
                     overwrite: bool, limit: int, state, exists: HTTPException) -> JSONResponse:
    """The upload received into a hidden temporary file beside the target and probed (its
    first frame, on a worker thread); its conversion to the target .mp4 queued as a job, which
    removes the temporary file (and the folders made for it, if the job leaves them empty) when
    it ends. Refused here, the temporary file and those folders go at once."""
    with folders.making(folder) as made:
        fd, name = tempfile.mkstemp(prefix=".upload-", suffix=Path(original).suffix,
                                    dir=folder)
    received = Path(name)
    queued = False
    try:
        with os.fdopen(fd, "wb") as handle:
            await _receive(file, handle, limit)
        await run_in_threadpool(probe, received, original)
        job = state.jobs.start("convert", {
            "received": received.relative_to(state.data_dir).as_posix(), "name": original,
            "out": target.relative_to(state.data_dir).as_posix(), "overwrite": overwrite,
            "limit_bytes": limit,
            "made": [f.relative_to(state.data_dir).as_posix() for f in made]}, internal=True)
        queued = True  # the job removes the received file from here on
    except ConvertError as exc:
        raise HTTPException(422, str(exc)) from None
    except JobParamError as exc:
        if exc.status == 409 and target.exists() and not overwrite:
            raise exists from None  # it appeared while this upload was received
        raise HTTPException(exc.status, "; ".join(m for _, m in exc.errors)) from None
    finally:
        if not queued:  # refused, or the request was cut: nothing of it stays
            received.unlink(missing_ok=True)
            folders.remove_empty(made)
    return JSONResponse(state.jobs.snapshot(job.id), status_code=202,
                        headers={"Location": f"/api/jobs/{job.id}"})
