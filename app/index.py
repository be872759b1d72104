"""An index of the data folder, updated (not rescanned) as requests come in.

Every run lookup used to walk the whole data folder (``rglob``): with 2000 unrelated files a
frame request cost 5x more. The index keeps, per folder, its modification time and its entries.
:meth:`DataIndex.refresh` stats the known folders (not the files) and re-reads only those whose
modification time changed, which is where a file was added, removed or renamed (atomic writes
rename). It runs at most every ``interval_s`` unless forced, so a burst of frame requests for a
known run costs no file-system work at all; an unknown id forces one refresh before the 404.

Symlinks are followed only when they resolve inside one of the index's roots, so a link in the
data folder that points elsewhere is neither listed nor served.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class _Folder:
    mtime_ns: int
    files: set[str] = field(default_factory=set)
    folders: set[str] = field(default_factory=set)


class DataIndex:
    """The files under ``root`` (confined to ``roots``), kept up to date cheaply."""

    def __init__(self, root: Path, roots: list[Path] | None = None, interval_s: float = 0.5):
        self.root = Path(root).resolve()
        self.roots = [self.root] + [Path(r).resolve() for r in roots or []]
        self.interval_s = interval_s
        self._folders: dict[Path, _Folder] = {}
        self._lock = threading.RLock()
        self._checked = -float("inf")
        self.generation = 0
        """Incremented whenever the set of files changed (for caches built on the index)."""
        self._memo: dict[tuple[str, str | None], list[Path]] = {}
        self._memo_generation = -1

    def confined(self, path: Path) -> bool:
        """``path`` (resolved) is inside one of the roots."""
        resolved = Path(os.path.realpath(path))
        return any(resolved == r or r in resolved.parents for r in self.roots)

    def refresh(self, force: bool = False) -> bool:
        """Bring the index up to date; True when anything changed. At most every
        ``interval_s`` seconds unless ``force``."""
        with self._lock:
            now = time.monotonic()
            if not force and now - self._checked < self.interval_s:
                return False
            self._checked = now
            changed = False
            if not self._folders:
                changed = self._scan(self.root)
            else:
                for folder in list(self._folders):
                    if folder not in self._folders:
                        continue  # dropped while rescanning its parent
                    try:
                        mtime = os.stat(folder).st_mtime_ns
                    except OSError:
                        self._drop(folder)
                        changed = True
                        continue
                    if mtime != self._folders[folder].mtime_ns:
                        changed |= self._scan(folder)
            if changed:
                self.generation += 1
            return changed

    def _scan(self, folder: Path) -> bool:
        """Re-read one folder's entries (and scan new subfolders); True when they changed."""
        try:
            mtime = os.stat(folder).st_mtime_ns
            entries = list(os.scandir(folder))
        except OSError:
            self._drop(folder)
            return True
        files, folders = set(), set()
        for entry in entries:
            if entry.name.startswith("."):
                continue
            try:
                if entry.is_symlink() and not self.confined(Path(entry.path)):
                    continue
                if entry.is_dir():
                    folders.add(entry.name)
                elif entry.is_file():
                    files.add(entry.name)
            except OSError:
                continue
        old = self._folders.get(folder)
        self._folders[folder] = _Folder(mtime, files, folders)
        changed = old is None or old.files != files or old.folders != folders
        for name in (old.folders - folders) if old else ():
            self._drop(folder / name)
        for name in folders:
            sub = folder / name
            if sub not in self._folders and os.path.realpath(sub) not in (
                    os.path.realpath(p) for p in self._ancestors(folder)):
                changed |= self._scan(sub)
        return changed

    def _ancestors(self, folder: Path) -> list[Path]:
        return [folder, *folder.parents]

    def _drop(self, folder: Path) -> None:
        for known in [f for f in self._folders if f == folder or folder in f.parents]:
            del self._folders[known]

    def files(self, suffix: str = "", name: str | None = None) -> list[Path]:
        """Indexed files ending with ``suffix`` (or named ``name``), sorted; kept until the
        index changes, so a lookup costs nothing however many other files there are."""
        with self._lock:
            key = (suffix, name)
            if self._memo_generation != self.generation:
                self._memo, self._memo_generation = {}, self.generation
            if key not in self._memo:
                self._memo[key] = sorted(folder / f for folder, entry in self._folders.items()
                                         for f in entry.files
                                         if (name is None and f.endswith(suffix)) or f == name)
            return list(self._memo[key])

    def has(self, path: Path) -> bool:
        """``path`` is an indexed file."""
        with self._lock:
            entry = self._folders.get(path.parent)
            return entry is not None and path.name in entry.files
