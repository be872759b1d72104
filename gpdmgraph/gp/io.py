"""npz files without pickle: reads that turn any damage into one error class (writes go
through :mod:`gpdmgraph.atomic`)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from gpdmgraph.errors import InputError
from gpdmgraph.validate import not_an_npz

MODEL_FILE = "a model is NAME.gpdmgraph.npz, written by 'gpdmgraph train'"


def not_a_model_file(path: str | Path) -> str | None:
    """Why ``path`` is no model file before numpy reads it (a folder, no such file, an empty
    file, a file that is not an npz archive), or None when it begins as one (a .bvh given as a
    model was said to hold "pickled objects")."""
    return not_an_npz(path, "model", MODEL_FILE)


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
