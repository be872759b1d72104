"""What an upload is checked for before it is put in the data folder, by the readers that will
use it: a camera file as :meth:`Camera.load <gpdmgraph.vision.camera.Camera.load>` reads a
bundle's ``camera.json`` (at most 1 MiB), an ``.mp4`` by its first frame and frame rate
(:func:`app.convert.probe`, as an ``.avi`` or ``.mov`` is before its conversion), a mocap file
by the parser a job reads it with (:mod:`gpdmgraph.motion`): a ``.bvh`` or an ``.asf`` alone,
an ``.amc`` against the skeleton beside it in its folder (:func:`skeleton_names`), which must
be uploaded first; an image as a PNG or JPEG of a camera's size at most that OpenCV decodes
(as a bundle's ``background.png`` is read).

Each check is bounded in time whatever the file holds: a mocap file is parsed in its first
:data:`HEAD_BYTES` only (its hierarchy or skeleton and the frames there), not to its end; an
image is decoded only once its header says it is no larger than a camera's. A file
that fails one is refused with an :class:`~gpdmgraph.errors.InputError` naming the uploaded
file (not the temporary one it was received in; other paths relative to the data folder) and
saying what is wrong."""

from __future__ import annotations

import os
from pathlib import Path

import cv2

from app.convert import probe
from gpdmgraph.errors import InputError
from gpdmgraph.motion.asf_amc import parse_amc, parse_asf, skeleton_names
from gpdmgraph.motion.bvh import parse_bvh
from gpdmgraph.vision.camera import MAX_IMAGE_SIDE, Camera

HEAD_BYTES = 4 * 1024 * 1024
"""How much of a mocap file is parsed: all of each bundled one (the longest, 135_06.amc, is
2.4 MiB), in 1.5 s at most on one core here; how much of an image is searched for its size."""
PNG = b"\x89PNG\r\n\x1a\n"


def check(kind: str, received: Path, target: Path, data_dir: Path) -> None:
    """Check the upload that will be ``target``, received at ``received`` (a temporary file
    with its suffix); InputError whose message begins with the upload's name when it is not
    what its kind and name say."""
    name = target.name
    try:
        if kind == "camera":
            Camera.load(received)
        elif kind == "video":
            probe(received, name)
        elif kind == "mocap":
            _mocap(received, target, data_dir.resolve())
        else:
            _image(received, name)
    except InputError as exc:
        message = str(exc).replace(str(received), name)
        raise InputError(message.replace(f"{data_dir.resolve()}{os.sep}", "")) from None


def _mocap(received: Path, target: Path, root: Path) -> None:
    """Parse a mocap upload's start; an AMC against the first ASF of :func:`skeleton_names`
    beside ``target`` (a file inside the data folder ``root``)."""
    suffix = target.suffix.lower()
    if suffix == ".bvh":
        parse_bvh(received, head_bytes=HEAD_BYTES)
    elif suffix == ".asf":
        parse_asf(received, head_bytes=HEAD_BYTES)
    else:
        beside = (target.with_name(n) for n in skeleton_names(target))
        skeleton = next((p for p in beside if p.is_file() and root in p.resolve().parents),
                        None)
        if skeleton is None:
            looked = " or ".join(n for n in skeleton_names(target) if n.endswith(".asf"))
            raise InputError(f"an AMC is read with its skeleton, and there is no {looked} "
                             "beside it; upload the skeleton to that folder first", target.name)
        try:
            asf = parse_asf(skeleton, head_bytes=HEAD_BYTES)
        except InputError as exc:
            raise InputError(f"its skeleton cannot be read: {exc}", target.name) from None
        parse_amc(received, asf, head_bytes=HEAD_BYTES)


def _image(received: Path, name: str) -> None:
    """A PNG or JPEG no larger than a camera's image (:data:`MAX_IMAGE_SIDE`, read from its
    header before anything is decoded, so a small file cannot unpack to gigabytes) that
    OpenCV decodes, as a bundle's ``background.png`` is read."""
    with open(received, "rb") as handle:
        head = handle.read(HEAD_BYTES)
    size = _png_size(head) if head.startswith(PNG) else _jpeg_size(head)
    if size is None:
        raise InputError("not a PNG or JPEG image (no image header)", name)
    width, height = size
    if not (0 < width <= MAX_IMAGE_SIDE and 0 < height <= MAX_IMAGE_SIDE):
        raise InputError(f"its header says {width} x {height} pixels; an image is 1 to "
                         f"{MAX_IMAGE_SIDE} on a side", name)
    if cv2.imread(str(received), cv2.IMREAD_COLOR) is None:
        raise InputError("OpenCV cannot decode the image (cut short or damaged?)", name)


def _png_size(head: bytes) -> tuple[int, int] | None:
    """Width and height from a PNG's IHDR chunk, which comes first."""
    if len(head) < 24 or head[12:16] != b"IHDR":
        return None
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def _jpeg_size(head: bytes) -> tuple[int, int] | None:
    """Width and height from a JPEG's frame header (SOF), found by walking its segments."""
    if not head.startswith(b"\xff\xd8"):
        return None
    i = 2
    while i + 4 <= len(head) and head[i] == 0xFF:
        marker = head[i + 1]
        if marker == 0xFF:  # a fill byte
            i += 1
            continue
        length = int.from_bytes(head[i + 2:i + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            if i + 9 > len(head):
                return None
            return (int.from_bytes(head[i + 7:i + 9], "big"),
                    int.from_bytes(head[i + 5:i + 7], "big"))
        if length < 2:
            return None
        i += 2 + length
    return None
