"""The folders an upload makes in the data folder, and their removal when it keeps nothing there.

An upload into a folder that does not exist makes it (and the folders missing above it); when
the upload is refused, or the conversion it started fails or is cancelled, those folders go
again, so a refusal leaves the data folder as it was. Uploads run on the server's event loop but
a conversion's end runs on a job's thread, so making and removing take one lock, and a folder an
upload is writing its first file in (:func:`making`) is never removed by another's refusal.
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_lock = threading.Lock()
_writing: Counter[Path] = Counter()
"""Folders an upload is making its first file in (:func:`making`), with how many are."""


@contextmanager
def making(folder: Path) -> Iterator[list[Path]]:
    """Make ``folder`` and the folders missing above it for the block, which creates the
    upload's first file in it; yields the folders made here, outermost first. When the block
    raises, those of them still empty are removed again."""
    folder = Path(folder)
    with _lock:
        made = [f for f in (folder, *folder.parents) if not f.exists()][::-1]
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError:
            _remove_empty([f for f in made if f.is_dir()])
            raise
        _writing[folder] += 1
    failed = True
    try:
        yield made
        failed = False
    finally:
        with _lock:
            _writing[folder] -= 1
            if not _writing[folder]:
                del _writing[folder]
            if failed:
                _remove_empty(made)


def remove_empty(folders: list[Path]) -> None:
    """Remove ``folders`` (outermost first, as :func:`making` gives them) that are empty,
    innermost first; one that holds anything, or that an upload is writing in, stays, and so do
    the folders above it."""
    with _lock:
        _remove_empty(folders)


def _remove_empty(folders: list[Path]) -> None:
    for folder in reversed(folders):
        if any(f == folder or folder in f.parents for f in _writing):
            return
        try:
            folder.rmdir()
        except OSError:  # something was put there after all: keep it
            return
