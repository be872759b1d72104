"""Atomic file writes: write a temporary file beside the target, then rename it into place.

A reader never sees half a file, and a crash or an error mid-write leaves the old file (or no
file) behind, never a broken one. Every writer in gpdmgraph and the app goes through here.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # matplotlib is imported only by the code that draws
    import matplotlib.figure

FILE_MODE = 0o644
"""Permissions of written files (mkstemp would leave them readable by the owner only)."""


@contextmanager
def atomic_path(path: str | Path, replace: bool = True) -> Iterator[Path]:
    """A temporary path in ``path``'s folder, with the same suffix (OpenCV and matplotlib pick
    the format by it); renamed onto ``path`` when the block ends without an error, else
    deleted. With ``replace=False`` an existing ``path`` is never replaced, even one that
    appeared while the block ran: FileExistsError then, and the temporary file is deleted (a
    hard link puts the file in place only if the name is free, in one step)."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}-", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, FILE_MODE)
        if replace:
            os.replace(tmp, path)
        else:
            os.link(tmp, path)  # FileExistsError when the name is taken
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: str | Path, text: str) -> Path:
    """Write a text file atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_npz(path: str | Path, arrays: dict[str, np.ndarray],
              compressed: bool = False) -> Path:
    """Write arrays to an ``.npz`` atomically (through a handle, so no suffix is appended)."""
    save = np.savez_compressed if compressed else np.savez
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        save(handle, **arrays)
    return Path(path)


def save_figure(fig: matplotlib.figure.Figure, path: str | Path, dpi: int = 110) -> Path:
    """Save a matplotlib figure atomically (format from the suffix) and close it."""
    import matplotlib.pyplot as plt

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi)
    finally:
        plt.close(fig)
    return Path(path)
