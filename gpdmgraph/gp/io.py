"""npz files without pickle: reads that turn any damage into one error class (writes go
through :mod:`gpdmgraph.atomic`)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from gpdmgraph.errors import InputError


def read_npz(path: str | Path, error: type[InputError]) -> dict[str, np.ndarray]:
    """Every array of an npz file (no pickle); a missing, truncated or corrupt file -> ``error``."""
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise error("not an npz archive", path)
        with data:
            return {name: data[name] for name in data.files}
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as exc:
        if isinstance(exc, InputError):
            raise
        reason = "it holds pickled objects, which are never loaded" if "pickle" in str(exc) \
            else str(exc)
        raise error(f"cannot read model file: truncated or corrupt ({reason})", path) from exc


def header_array(header: dict) -> np.ndarray:
    """A JSON header as a 0-d unicode array (stored without pickle)."""
    return np.array(json.dumps(header, sort_keys=True))


def parse_header(value: np.ndarray, field: str, error: type[InputError]) -> dict:
    """The dict stored by :func:`header_array`; anything else -> ``error`` naming the field."""
    try:
        header = json.loads(str(value[()]))
    except (json.JSONDecodeError, TypeError, IndexError) as exc:
        raise error(f"field '{field}' is not a JSON header ({exc})") from exc
    if not isinstance(header, dict):
        raise error(f"field '{field}' is not a JSON object")
    return header
