"""npz files without pickle: reads that turn any damage into one error class (writes go
through :mod:`gpdmgraph.atomic`)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from gpdmgraph.errors import InputError

ZIP_MAGIC = b"PK\x03\x04"
"""How an npz archive (a zip file) begins."""
MODEL_FILE = "a model is NAME.gpdmgraph.npz, written by 'gpdmgraph train'"


def not_a_model_file(path: str | Path) -> str | None:
    """Why ``path`` is no model file before numpy reads it (a folder, no such file, an empty
    file, a file that is not an npz archive), or None when it begins as one. numpy reads a file
    of any other content as a pickle, so a .bvh given as a model was said to hold "pickled
    objects"."""
    path = Path(path)
    if path.is_dir():
        return f"is a folder, not a model file ({MODEL_FILE})"
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(ZIP_MAGIC))
    except FileNotFoundError:
        return "model file does not exist"
    except OSError as exc:
        return f"cannot read model file ({exc.strerror})"
    if not head:
        return f"model file is empty ({MODEL_FILE})"
    if head == ZIP_MAGIC:
        return None
    if head[:1] == b"\x80":  # the pickle protocol's first byte
        return "not a model file: it holds pickled objects, which are never loaded"
    return f"not a model file: not an npz archive ({MODEL_FILE})"


def read_npz(path: str | Path, error: type[InputError]) -> dict[str, np.ndarray]:
    """Every array of a model's npz file (no pickle); a missing, truncated or corrupt file, or
    one that is no npz archive -> ``error`` saying which."""
    if (why := not_a_model_file(path)) is not None:
        raise error(why, path)
    try:
        with np.load(path, allow_pickle=False) as data:  # a zip: an NpzFile
            return {name: data[name] for name in data.files}
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as exc:
        raise error(f"cannot read model file: truncated or corrupt ({exc})", path) from exc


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
