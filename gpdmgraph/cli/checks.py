"""Checks of every command's parsed arguments, in one place, before any command runs.

argparse converts types; this module checks values. :data:`RULES` gives the range of each
numeric option by its name (the same option means the same thing in every command); a numeric
option without a rule must still be finite and >= 0. Text options may not hold a NUL
character, and ``--out`` must be writable as the kind of output the command makes. A bad value
is an :class:`InputError` naming the flag, which the CLI prints in one line with exit status 2.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gpdmgraph.errors import InputError
from gpdmgraph.validate import check_int, check_number, check_text


@dataclass(frozen=True)
class Integer:
    low: int
    high: int

    def __call__(self, value: Any, flag: str) -> int:
        return check_int(value, flag, low=self.low, high=self.high)


@dataclass(frozen=True)
class Number:
    low: float
    high: float
    low_open: bool = False

    def __call__(self, value: Any, flag: str) -> float:
        return check_number(value, flag, low=self.low, high=self.high, low_open=self.low_open)


def frame_range(value: Any, flag: str) -> str:
    """``A:B`` with its ends in order and counted from 1 (either end may be left out); the
    take's length is checked when it is loaded."""
    text = check_text(value, flag, max_len=64)
    first, colon, last = text.partition(":")
    if not colon or not all(part.isdigit() for part in (first, last) if part):
        raise InputError(f"{flag} must look like A:B (1-based, inclusive), not {text!r}")
    if first and int(first) < 1:
        raise InputError(f"{flag} {text}: frames are counted from 1")
    if first and last and int(first) > int(last):
        raise InputError(f"{flag} {text}: the first frame is after the last")
    return text


RULES: dict[str, Callable[[Any, str], Any]] = {
    "frames": frame_range,
    "seed": Integer(0, 2**32 - 1),
    "seeds": Integer(1, 1000),
    "particles": Integer(1, 200_000),
    "annealing": Integer(1, 50),
    "workers": Integer(1, 1024),
    "latent_dim": Integer(1, 50),
    "iterations": Integer(1, 1_000_000),
    "clip": Integer(2, 1_000_000),
    "window": Integer(3, 1_000_000),
    "min_separation": Integer(1, 1_000_000),
    "port": Integer(1, 65534),  # the 3D scene takes PORT + 1
    "fps": Number(0.0, 10000.0, low_open=True),
    "azimuth": Number(-360.0, 360.0),
    "threshold": Number(0.0, 1e6, low_open=True),
    "speed_noise": Number(0.0, 1.0),
    "speed_spread": Number(0.0, 3.0),
    "speed_reversion": Number(0.0, 1.0),
    "ground_noise": Number(0.0, 1000.0),
    "relocate_share": Number(0.0, 1.0),
    "relocate_search": Integer(0, 1_000_000),
    "mixture_floor": Number(0.0, 1.0),
    "mixture_switch": Number(0.0, 1.0),
    "likelihood_scale": Number(0.0, 10.0, low_open=True),
}
"""Option name (argparse ``dest``) -> check of its value."""

OUTPUT_KINDS: dict[str, str] = {"train": "file", "track": "file", "render": "folder",
                                "experiment": "folder"}
"""What ``--out`` names for each command: a file (or a run's file stem) or a folder."""


def flag_name(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def check_arguments(args: argparse.Namespace) -> list[Path]:
    """Check every option of a parsed command line; raises InputError naming the flag.
    Returns the folders ``--out`` needs that do not exist yet (see :func:`check_output`)."""
    for dest, value in sorted(vars(args).items()):
        if value is None or callable(value) or dest in ("command", "experiment"):
            continue
        flag = flag_name(dest)
        rule = RULES.get(dest)
        values = value if isinstance(value, list) else [value]
        for item in values:
            if rule is not None:
                rule(item, flag)
            elif isinstance(item, bool):
                continue
            elif isinstance(item, float):
                check_number(item, flag, low=0.0)
            elif isinstance(item, int):
                check_int(item, flag, low=0)
            elif isinstance(item, str):
                check_text(item, flag, max_len=4096)
    out = getattr(args, "out", None)
    if isinstance(out, str):
        if not getattr(args, "overwrite", True):
            check_not_replacing(Path(out), args.command)
        return check_output(Path(out), OUTPUT_KINDS.get(args.command, "file"))
    return []


def check_not_replacing(path: Path, command: str) -> None:
    """Refuse an ``--out`` that would replace a bundle, model or run already there (other runs
    may refer to it: a bundle rendered again under a run leaves the run on another video)."""
    from gpdmgraph.track.run import run_paths

    if command == "track":
        existing = [p for p in run_paths(path) if p.exists()]
    elif command == "render":
        existing = [path] if path.is_dir() and any(path.iterdir()) else []
    else:
        existing = [path] if path.is_file() else []
    if existing:
        raise InputError("--out exists; give --overwrite to replace it", existing[0])


def check_output(path: Path, kind: str) -> list[Path]:
    """``--out`` can be written: not a folder when a file is made (nor a file when a folder
    is), and the nearest existing folder above it is a folder we may write in. Returns the
    folders above ``--out`` that do not exist yet, outermost first: the command makes them
    (:func:`make_folders`), says so, and removes them again if it fails."""
    if kind == "file" and path.is_dir():
        raise InputError("--out names a folder; give a file name", path)
    if kind == "folder" and path.exists() and not path.is_dir():
        raise InputError("--out names a file; give a folder", path)
    parent = path.parent if kind == "file" else path
    while not parent.exists():
        if parent.parent == parent:
            break
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise InputError(f"--out cannot be made: {parent} is a file, not a folder", path)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"--out cannot be written: no permission in folder {parent}", path)
    missing = []
    folder = path.absolute().parent
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    return missing[::-1]


def make_folders(folders: list[Path]) -> list[Path]:
    """Make ``folders`` (outermost first); returns those made here."""
    made = []
    for folder in folders:
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise InputError(f"--out: cannot make folder {folder}: {exc.strerror}") from None
        made.append(folder)
    return made


def remove_empty(folders: list[Path]) -> None:
    """Remove ``folders`` that are still empty, innermost first (a failed command leaves no
    folder it made behind)."""
    for folder in reversed(folders):
        try:
            folder.rmdir()
        except OSError:  # something was written there after all: keep it
            return
