"""Reading mocap text files: any line ending, Latin-1 safe, numbers checked with file and line."""

from __future__ import annotations

import math
from pathlib import Path

from gpdmgraph.errors import MocapFormatError


def read_lines(path: str | Path) -> list[str]:
    """Lines of a text file with ``\\r`` stripped; Latin-1 so stray bytes in comments never fail."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise MocapFormatError("file not found", path=path) from None
    except OSError as exc:
        raise MocapFormatError(f"cannot read: {exc.strerror}", path=path) from None
    if not data.strip():
        raise MocapFormatError("file is empty", path=path)
    return data.decode("latin-1").replace("\r\n", "\n").replace("\r", "\n").split("\n")


def parse_floats(tokens: list[str], path: str | Path, line: int) -> list[float]:
    """Floats of tokens; a non-number or a NaN/inf is an error naming the file and line."""
    values = []
    for token in tokens:
        try:
            value = float(token)
        except ValueError:
            raise MocapFormatError(f"{token!r} is not a number", path=path, line=line) from None
        if not math.isfinite(value):
            raise MocapFormatError(f"value {token!r} is not finite", path=path, line=line)
        values.append(value)
    return values
