"""Printing command results: one JSON object, or aligned readable lines; progress on stderr."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

from gpdmgraph.validate import dumps_strict, plain

T = TypeVar("T")


def emit(result: dict, as_json: bool) -> None:
    """Print a command result on stdout: strict JSON (a NaN or infinite value is an InputError
    naming its field, printed before anything reaches stdout), or readable lines."""
    text = dumps_strict(result)
    if as_json:
        print(text)
        return
    result = plain(result)
    width = max((len(k) for k in result), default=0)
    for key, value in result.items():
        if isinstance(value, list) and len(value) > 12:
            shown = ", ".join(str(v) for v in value[:12]) + f", ... ({len(value)} values)"
        elif isinstance(value, float):
            shown = f"{value:.4g}"
        else:
            shown = str(value)
        print(f"{key:<{width}}  {shown}")


def add_overwrite_flag(parser: Any, what: str) -> None:
    """``--overwrite``: without it a command refuses an ``--out`` that already holds ``what``."""
    parser.add_argument("--overwrite", action="store_true",
                        help=f"replace {what} already at --out (without it the command refuses)")


def add_json_flag(parser: Any) -> None:
    """The ``--json`` flag every result-printing command takes."""
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def progress(iterable: Iterable[T], total: int | None = None, desc: str = "") -> Iterator[T]:
    """A progress bar on stderr (tqdm), quiet when stderr is not a terminal unless forced."""
    from tqdm import tqdm

    yield from tqdm(iterable, total=total, desc=desc, file=sys.stderr, leave=False,
                    disable=None, dynamic_ncols=True)


def progress_callback(total: int, desc: str) -> tuple[Callable[[int], None], Callable[[], None]]:
    """A (update(n_done), close()) pair drawing a tqdm bar on stderr, for library callbacks."""
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, file=sys.stderr, leave=False, disable=None,
               dynamic_ncols=True)

    def update(done: int) -> None:
        bar.update(max(0, min(done, total) - bar.n))

    return update, bar.close


def stage_progress(desc: str, file: Any = None) -> tuple[Callable[[float, str], None],
                                                          Callable[[], None]]:
    """A (report(fraction done, what is happening), close()) pair drawing a percentage bar on
    stderr that names the stage ("demo: tracking  52%"), for jobs of several stages whose
    callback gives a fraction (a bar of "520/1000 it" said neither what ran nor in what)."""
    from tqdm import tqdm

    bar = tqdm(total=1000, desc=desc, file=file or sys.stderr, leave=False, disable=None,
               dynamic_ncols=True, bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}")

    shown = [desc]  # kept here: a disabled bar (stderr not a terminal) has no .desc

    def report(fraction: float, what: str) -> None:
        label = f"{desc}: {what}" if what else desc
        bar.update(max(0, min(int(1000 * fraction), 1000) - bar.n))
        if shown[0] != label:  # a new stage is drawn at once
            shown[0] = label
            bar.set_description_str(label)

    return report, bar.close
