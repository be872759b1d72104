"""What an upload is checked for before it is put in the data folder, by the readers that will
use it: a camera file as :meth:`Camera.load <gpdmgraph.vision.camera.Camera.load>` reads a
bundle's ``camera.json`` (at most 1 MiB), an ``.mp4`` by its first frame and frame rate
(:func:`app.convert.probe`, as an ``.avi`` or ``.mov`` is before its conversion), a mocap file
by the parser a job reads it with (:mod:`gpdmgraph.motion`): a ``.bvh`` or an ``.asf`` alone,
an ``.amc`` against the skeleton beside it in its folder (:func:`skeleton_names`), which must
be uploaded first.

Each check is bounded in time whatever the file holds: a mocap file is parsed in its first
:data:`HEAD_BYTES` only (its hierarchy or skeleton and the frames there), not to its end. A file
that fails one is refused with an :class:`~gpdmgraph.errors.InputError` naming the uploaded
file (not the temporary one it was received in; other paths relative to the data folder) and
saying what is wrong."""

from __future__ import annotations

import os
from pathlib import Path

from app.convert import probe
from gpdmgraph.errors import InputError
from gpdmgraph.motion.asf_amc import parse_amc, parse_asf, skeleton_names
from gpdmgraph.motion.bvh import parse_bvh
from gpdmgraph.vision.camera import Camera

HEAD_BYTES = 4 * 1024 * 1024
"""How much of a mocap file is parsed: all of each bundled one (the longest, 135_06.amc, is
2.4 MiB), in 1.5 s at most on one core here."""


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
