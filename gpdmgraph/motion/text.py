"""Reading mocap text files: any line ending, Latin-1 safe, numbers checked with file and line."""

from __future__ import annotations

import math
from pathlib import Path

from gpdmgraph.errors import MocapFormatError

MAX_VALUE = 1e9
"""Largest magnitude of a number in a mocap file (positions, angles, lengths): anything bigger
is damage, and would overflow once scaled to millimetres."""

MAX_FILE_BYTES = 512 * 1024 * 1024
"""Largest mocap file read."""


def read_lines(path: str | Path) -> list[str]:
    """Lines of a text file with ``\\r`` stripped; Latin-1 so stray bytes in comments never fail."""
    return read_head(path, None)[0]


def read_head(path: str | Path, head_bytes: int | None) -> tuple[list[str], bool]:
    """The lines of :func:`read_lines` in the file's first ``head_bytes`` bytes (all of it when
    None; the line cut there is dropped), and whether the file goes on past them: a bounded
    look at a long file's start, whatever its size."""
    path = Path(path)
    try:
        if head_bytes is None and path.stat().st_size > MAX_FILE_BYTES:
            raise MocapFormatError(f"file is larger than {MAX_FILE_BYTES} bytes", path=path)
        with open(path, "rb") as handle:
            data = handle.read() if head_bytes is None else handle.read(head_bytes + 1)
    except FileNotFoundError:
        raise MocapFormatError("file not found", path=path) from None
    except IsADirectoryError:
        raise MocapFormatError("is a folder, not a mocap file", path=path) from None
    except OSError as exc:
        raise MocapFormatError(f"cannot read: {exc.strerror}", path=path) from None
    cut = head_bytes is not None and len(data) > head_bytes
    if cut:
        end = max(data.rfind(b"\n", 0, head_bytes), data.rfind(b"\r", 0, head_bytes))
        data = data[: end + 1]
        if not data:
            raise MocapFormatError(f"no line ends in its first {head_bytes} bytes: not a text "
                                   "mocap file", path=path, line=1)
    if not data.strip():
        raise MocapFormatError("file is empty", path=path, line=1)
    if b"\x00" in data:
        line = data[: data.index(b"\x00")].count(b"\n") + 1
        raise MocapFormatError("binary data (a NUL byte): not a text mocap file", path, line)
    return data.decode("latin-1").replace("\r\n", "\n").replace("\r", "\n").split("\n"), cut


def parse_floats(tokens: list[str], path: str | Path, line: int) -> list[float]:
    """Floats of tokens; a non-number, a NaN/inf or a value beyond :data:`MAX_VALUE` is an error
    naming the file and line."""
    values = []
    for token in tokens:
        try:
            value = float(token)
        except ValueError:
            raise MocapFormatError(f"{token!r} is not a number", path=path, line=line) from None
        if not math.isfinite(value):
            raise MocapFormatError(f"value {token!r} is not finite", path=path, line=line)
        if abs(value) > MAX_VALUE:
            raise MocapFormatError(f"value {token!r} is out of range (|v| > {MAX_VALUE:g})",
                                   path=path, line=line)
        values.append(value)
    return values


def exact_floats(tokens: list[str], count: int, what: str, path: str | Path,
                 line: int) -> list[float]:
    """Exactly ``count`` numbers (the tokens after a keyword), else an error naming ``what``."""
    if len(tokens) != count:
        plural = "a number" if count == 1 else f"{count} numbers"
        raise MocapFormatError(f"{what} needs {plural}, got {len(tokens)} value(s)", path, line)
    return parse_floats(tokens, path, line)


def exact_int(tokens: list[str], what: str, path: str | Path, line: int, low: int = 0,
              high: int = 10**9) -> int:
    """One whole number in [low, high] (the token after a keyword), else an error."""
    if len(tokens) != 1:
        raise MocapFormatError(f"{what} needs one whole number, got {len(tokens)} values", path,
                               line)
    value = parse_floats(tokens, path, line)[0]
    if value != int(value):
        raise MocapFormatError(f"{what} must be a whole number, got {tokens[0]!r}", path, line)
    if not low <= value <= high:
        raise MocapFormatError(f"{what} must be in {low}..{high}, got {int(value)}", path, line)
    return int(value)


def name_token(tokens: list[str], what: str, path: str | Path, line: int) -> str:
    """The one name after a keyword (``name lfemur``, ``JOINT Hips``), else an error."""
    if len(tokens) < 2:
        raise MocapFormatError(f"{what!r} is not followed by a name", path, line)
    return tokens[1]
