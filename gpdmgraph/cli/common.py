"""Arguments several commands share: mocap files (or bundled short names), --fps, --frames."""

from __future__ import annotations

import argparse
from pathlib import Path

from gpdmgraph import datasets
from gpdmgraph.motion import Motion, load_motion
from gpdmgraph.motion.motion import parse_frames


def add_mocap_options(parser: argparse.ArgumentParser, fps_default: float | None) -> None:
    """--skeleton, --fps and --frames, with the meaning the architecture gives them."""
    parser.add_argument("--skeleton", metavar="ASF",
                        help="ASF skeleton of an AMC file (default: found beside it by subject "
                             "prefix, 16_24.amc -> 16.asf)")
    fps_help = "resample to this frame rate first (must divide the file's rate)"
    if fps_default is not None:
        fps_help += f"; default {fps_default:g}"
    parser.add_argument("--fps", type=float, default=fps_default, help=fps_help)
    parser.add_argument("--frames", metavar="A:B",
                        help="keep frames A to B, 1-based and inclusive, counted after --fps")


def load_mocap(arg: str, args: argparse.Namespace) -> Motion:
    """A mocap path, or the short name of a bundled motion (e.g. 07_01), as the options ask."""
    path = Path(arg)
    if not path.exists() and arg in datasets.names():
        path = datasets.path(arg)
    motion = load_motion(path, getattr(args, "skeleton", None))
    if getattr(args, "fps", None) is not None:
        motion = motion.resample(args.fps)
    return parse_frames(getattr(args, "frames", None), motion)
