"""Arguments several commands share: mocap files (or bundled short names), --fps, --frames,
and run files."""

from __future__ import annotations

import argparse
from pathlib import Path

from gpdmgraph import datasets
from gpdmgraph.errors import InputError
from gpdmgraph.motion import Motion, load_motion
from gpdmgraph.motion.motion import parse_frames
from gpdmgraph.track.run import RUN_FILE, TrackingRun, run_paths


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
    elif not path.exists() and not path.suffix:  # not a file's name: a mistyped short name
        raise InputError(f"{arg!r} is neither a mocap file nor a bundled motion (bundled: "
                         f"{', '.join(datasets.names())})")
    motion = load_motion(path, getattr(args, "skeleton", None))
    fps = getattr(args, "fps", None)
    if fps is not None:
        recorded = motion
        motion = motion.resample(fps)
        if motion.fps != recorded.fps:
            try:
                return parse_frames(getattr(args, "frames", None), motion)
            except InputError as exc:
                why = str(exc).removeprefix(f"{exc.path}: ") if exc.path else str(exc)
                raise InputError(f"{why}, counted at --fps {fps:g} (the file has "
                                 f"{recorded.n_frames} frames at {recorded.fps:g} fps)",
                                 exc.path) from None
    return parse_frames(getattr(args, "frames", None), motion)


def load_run_file(arg: str) -> tuple[Path, TrackingRun]:
    """(the ``.run.npz``, the run) of a RUN argument: either of a run's file names or its stem.

    Another file that exists (a model, a capture's truth.npz) is refused by its own name: it is
    not a run, rather than a file of another name that does not exist."""
    path = Path(arg)
    npz, _ = run_paths(path)
    if not npz.is_file() and (path.is_file() or path.is_dir()):
        what = "a folder, not a run file" if path.is_dir() else "not a run file"
        raise InputError(f"is {what} ({RUN_FILE})", path)
    return npz, TrackingRun.load(npz)
