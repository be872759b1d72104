"""What an upload is checked for before it is put in the data folder, by the readers that will
use it: a camera file as :meth:`Camera.load <gpdmgraph.vision.camera.Camera.load>` reads a
bundle's ``camera.json`` (at most 1 MiB), an ``.mp4`` by its first frame and frame rate
(:func:`app.convert.probe`, as an ``.avi`` or ``.mov`` is before its conversion).

Each check is bounded in time whatever the file holds; a file that fails one is refused with a
:class:`~gpdmgraph.errors.InputError` naming the uploaded file (not the temporary one it was
received in) and saying what is wrong."""

from __future__ import annotations

from pathlib import Path

from app.convert import probe
from gpdmgraph.errors import InputError
from gpdmgraph.vision.camera import Camera


def check(kind: str, received: Path, name: str) -> None:
    """Check the upload ``name`` of ``kind``, received at ``received`` (a temporary file with
    its suffix); InputError whose message begins with ``name`` when it is not what it says."""
    try:
        if kind == "camera":
            Camera.load(received)
        elif kind == "video":
            probe(received, name)
    except InputError as exc:
        raise InputError(_renamed(exc, received, name)) from None


def _renamed(exc: InputError, received: Path, name: str) -> str:
    """The error's message with the temporary file's path replaced by the upload's name."""
    return str(exc).replace(str(received), name)
