"""The one validation layer for what comes in: numbers, integers, text, arrays, JSON.

Every check returns the checked (and converted) value or raises an :class:`InputError` (or the
subclass the caller names) whose message names the field and, through ``path`` and ``line``,
the file and line. The rules are the same everywhere: numbers are finite and in range, a
boolean is not a number (``true`` is not a frame), text has no NUL byte and no lone surrogate
and a bounded length, JSON has no NaN or Infinity, is UTF-8 and bounded in size.
Outgoing JSON is strict too (:func:`dumps_strict`): a result that would be NaN is an error.
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from gpdmgraph.errors import InputError

MAX_TEXT = 4096
"""Default longest accepted text field (characters)."""

MAX_JSON_BYTES = 10 * 1024 * 1024
"""Largest JSON file read (camera.json, meta.json, run headers, initial poses)."""

INT64_MAX = 2**63 - 1


NPZ_MAGIC = b"PK\x03\x04"
"""How an npz archive (a zip file) begins."""


def npz_kind(path: str | Path) -> str:
    """What ``path`` is, looked at before numpy reads it: ``npz`` (it begins as a zip archive,
    as an npz does), ``folder``, ``missing``, ``empty``, ``pickle`` (the pickle protocol's first
    byte) or ``other``. numpy reads a file of any other content as a pickle, so its own error for
    a text file speaks of "pickled data" and of how to load it unsafely; the callers say what
    the file is instead. OSError when the file cannot be read."""
    path = Path(path)
    if path.is_dir():
        return "folder"
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(NPZ_MAGIC))
    except FileNotFoundError:
        return "missing"
    if not head:
        return "empty"
    if head == NPZ_MAGIC:
        return "npz"
    return "pickle" if head[:1] == b"\x80" else "other"


def not_an_npz(path: str | Path, noun: str, what_it_is: str) -> str | None:
    """Why ``path``, given as a ``noun`` file (model, run) that should be an npz archive, is
    none, in a user's words (``what_it_is`` says what such a file is and what writes it); None
    when it begins as an npz. See :func:`npz_kind`."""
    try:
        kind = npz_kind(path)
    except OSError as exc:
        return f"cannot read {noun} file ({exc.strerror})"
    return {"folder": f"is a folder, not a {noun} file ({what_it_is})",
            "missing": f"{noun} file does not exist",
            "empty": f"{noun} file is empty ({what_it_is})",
            "pickle": f"not a {noun} file: it holds pickled objects, which are never loaded",
            "other": f"not a {noun} file: not an npz archive ({what_it_is})"}.get(kind)


def _fail(error: type[InputError], message: str, path: str | Path | None,
          line: int | None) -> InputError:
    return error(message, path=path, line=line)


def check_number(value: Any, field: str, *, low: float | None = None,
                 high: float | None = None, low_open: bool = False,
                 error: type[InputError] = InputError, path: str | Path | None = None,
                 line: int | None = None) -> float:
    """``value`` as a finite float in [low, high] (``(low, high]`` with ``low_open``)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise _fail(error, f"{field} must be a number, got {_show(value)}", path, line)
    number = float(value)
    if not math.isfinite(number):
        raise _fail(error, f"{field} must be a finite number, got {number}", path, line)
    if low is not None and (number < low or (low_open and number == low)):
        relation = ">" if low_open else ">="
        raise _fail(error, f"{field} must be {relation} {low:g}, got {number:g}", path, line)
    if high is not None and number > high:
        raise _fail(error, f"{field} must be <= {high:g}, got {number:g}", path, line)
    return number


def check_int(value: Any, field: str, *, low: int | None = None, high: int | None = INT64_MAX,
              error: type[InputError] = InputError, path: str | Path | None = None,
              line: int | None = None) -> int:
    """``value`` as an int in [low, high]; booleans and floats are refused."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise _fail(error, f"{field} must be an integer, got {_show(value)}", path, line)
    number = int(value)
    if low is not None and number < low:
        raise _fail(error, f"{field} must be >= {low}, got {number}", path, line)
    if high is not None and number > high:
        raise _fail(error, f"{field} must be <= {high}, got {number}", path, line)
    return number


def text_problem(value: str, max_len: int = MAX_TEXT) -> str | None:
    """Why ``value`` is not acceptable text (NUL, lone surrogate, too long), or None."""
    if len(value) > max_len:
        return f"is longer than {max_len} characters ({len(value)})"
    if "\x00" in value:
        return "contains a NUL character"
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        return "contains a lone surrogate (not valid Unicode)"
    return None


def check_text(value: Any, field: str, *, max_len: int = MAX_TEXT, min_len: int = 0,
               error: type[InputError] = InputError, path: str | Path | None = None,
               line: int | None = None) -> str:
    """``value`` as a string of min_len..max_len characters, no NUL, no lone surrogate."""
    if not isinstance(value, str):
        raise _fail(error, f"{field} must be a string, got {_show(value)}", path, line)
    problem = text_problem(value, max_len)
    if problem is None and len(value) < min_len:
        problem = "is empty" if min_len == 1 else f"is shorter than {min_len} characters"
    if problem is not None:
        raise _fail(error, f"{field} {problem}", path, line)
    return value


def check_array(value: Any, field: str, *, kind: str = "f", shape: tuple | None = None,
                ndim: int | None = None, low: float | None = None, high: float | None = None,
                error: type[InputError] = InputError,
                path: str | Path | None = None) -> np.ndarray:
    """A numeric array of ``kind`` ('f' float64, 'i' int64), shape checked (None in ``shape``
    matches any length), finite, within [low, high]; strings, objects and booleans refused."""
    array = np.asarray(value)
    if array.dtype.kind not in ("f", "i", "u") or (kind == "i" and array.dtype.kind == "f"):
        wanted = "integers" if kind == "i" else "numbers"
        raise _fail(error, f"field {field!r} must hold {wanted}, holds {array.dtype}", path, None)
    if ndim is not None and array.ndim != ndim:
        raise _fail(error, f"field {field!r} must be {ndim}-D, has shape {array.shape}", path,
                    None)
    if shape is not None and (array.ndim != len(shape) or any(
            want is not None and want != got for want, got in zip(shape, array.shape,
                                                                  strict=True))):
        shown = tuple("N" if s is None else s for s in shape)
        raise _fail(error, f"field {field!r} has shape {array.shape}, expected {shown}", path,
                    None)
    array = array.astype(np.int64 if kind == "i" else np.float64)
    if kind == "f" and not np.all(np.isfinite(array)):
        raise _fail(error, f"field {field!r} has non-finite values", path, None)
    if array.size and low is not None and array.min() < low:
        raise _fail(error, f"field {field!r} has a value {array.min():g} < {low:g}", path, None)
    if array.size and high is not None and array.max() > high:
        raise _fail(error, f"field {field!r} has a value {array.max():g} > {high:g}", path, None)
    return array


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


# ---- JSON in ----------------------------------------------------------------------------------

def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def loads_strict(text: str | bytes, *, error: type[InputError] = InputError,
                 path: str | Path | None = None) -> Any:
    """Parse JSON text strictly: UTF-8, no NaN/Infinity, no lone surrogates, no nesting deeper
    than the interpreter's recursion limit; any failure is ``error`` naming the file (and the
    line where the decoder knows it)."""
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise _fail(error, f"not UTF-8 text (byte {exc.start}): not a JSON file", path,
                        None) from None
    try:
        data = json.loads(text, parse_constant=_refuse_constant)
    except json.JSONDecodeError as exc:
        raise _fail(error, f"not valid JSON ({exc.msg})", path, exc.lineno) from None
    except RecursionError:
        raise _fail(error, "not valid JSON (nested too deeply)", path, None) from None
    except ValueError as exc:
        raise _fail(error, f"not valid JSON ({exc})", path, None) from None
    bad = _first_bad_text(data)
    if bad is not None:
        raise _fail(error, f"JSON text {bad}", path, None)
    return data


def load_json(path: str | Path, *, error: type[InputError] = InputError,
              max_bytes: int = MAX_JSON_BYTES) -> Any:
    """Read a JSON file with :func:`loads_strict`; missing, unreadable or huge -> ``error``."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise _fail(error, f"JSON file is {size} bytes, more than {max_bytes}", path, None)
        data = path.read_bytes()
    except FileNotFoundError:
        raise _fail(error, "file not found", path, None) from None
    except IsADirectoryError:
        raise _fail(error, "is a folder, not a JSON file", path, None) from None
    except OSError as exc:
        raise _fail(error, f"cannot read ({exc.strerror})", path, None) from None
    return loads_strict(data, error=error, path=path)


def _first_problem(value: Any, where: str, leaf: Callable[[Any, str], str | None],
                   keys: bool = False) -> str | None:
    """The first problem ``leaf`` finds walking ``value`` (dicts and lists, depth first), with
    its field path (``a.b[3]``); ``keys`` also checks the dicts' keys, at their dict's path."""
    found = leaf(value, where)
    if found:
        return found
    if isinstance(value, dict):
        for key, item in value.items():
            inner = f"{where}.{key}" if where else str(key)
            found = (keys and _first_problem(key, where, leaf)) or \
                _first_problem(item, inner, leaf, keys)
            if found:
                return found
    elif isinstance(value, list):
        for i, item in enumerate(value):
            found = _first_problem(item, f"{where}[{i}]", leaf, keys)
            if found:
                return found
    return None


def _bad_text(value: Any, where: str) -> str | None:
    if not isinstance(value, str):
        return None
    problem = text_problem(value, max_len=MAX_JSON_BYTES)
    return None if problem is None else f"at {where or 'top level'} {problem}"


def _first_bad_text(data: Any, where: str = "") -> str | None:
    return _first_problem(data, where, _bad_text, keys=True)


# ---- JSON out ---------------------------------------------------------------------------------

def plain(value: Any) -> Any:
    """JSON-ready copy (numpy scalars and arrays become Python values, tuples lists)."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


def first_non_finite(value: Any, where: str = "") -> str | None:
    """The field path (``a.b[3]``) of the first NaN or infinite number in ``value``, or None."""
    return _first_problem(value, where, _non_finite)


def _non_finite(value: Any, where: str) -> str | None:
    if isinstance(value, float) and not math.isfinite(value):
        return where or "(the result)"
    return None


def dumps_strict(value: Any, **kwargs: Any) -> str:
    """Strict JSON of ``value``: a NaN or infinite number is an InputError naming its field."""
    value = plain(value)
    bad = first_non_finite(value)
    if bad is not None:
        raise InputError(f"result field {bad!r} is not a finite number (NaN or infinite): the "
                         "input gives no meaningful value")
    return json.dumps(value, allow_nan=False, **kwargs)


@contextmanager
def about(path: str | Path) -> Iterator[None]:
    """Inside the block, an InputError that names no file is re-raised naming ``path``."""
    try:
        yield
    except InputError as exc:
        if exc.path is not None:
            raise
        message = str(exc)
        raise type(exc)(message, path=path, line=exc.line) from exc
