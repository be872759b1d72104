"""Load any supported mocap file (ASF/AMC or BVH) by its extension."""

from __future__ import annotations

from pathlib import Path

from gpdmgraph.errors import MocapFormatError
from gpdmgraph.motion.asf_amc import load_asf_amc
from gpdmgraph.motion.bvh import parse_bvh
from gpdmgraph.motion.motion import Motion


def load_motion(path: str | Path, skeleton: str | Path | None = None) -> Motion:
    """A :class:`Motion` from an ``.amc`` (with its ASF, found beside it or given) or ``.bvh``."""
    path = Path(path)
    if path.is_dir():
        raise MocapFormatError("is a folder, not a mocap file", path)
    if not path.is_file():
        raise MocapFormatError("file not found", path)
    suffix = path.suffix.lower()
    if suffix == ".amc":
        return load_asf_amc(path, skeleton)
    if suffix == ".bvh":
        if skeleton is not None:
            raise MocapFormatError("a BVH file carries its own skeleton; drop --skeleton", path)
        return parse_bvh(path)
    raise MocapFormatError(
        f"unknown mocap format {path.suffix!r}: give an .amc (with its .asf) or a .bvh file", path)
