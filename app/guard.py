"""Nothing the app writes may replace a file that is in use, even when overwriting is asked.

In use: the annotation database (and its SQLite journal files), and every capture bundle and
model file that a run of the data folder refers to. A job's outputs and an upload's target are
checked here before anything is written (:meth:`OutputGuard.check`); ``overwrite`` only ever
replaces a file nothing else needs. The job manager calls the guard (``JobManager(guard=...)``)
when a job is submitted and again when it starts; the upload route calls it directly.
"""

from __future__ import annotations

from pathlib import Path

from app.jobs import JobParamError
from app.runs import Registry
from gpdmgraph.errors import InputError

SQLITE_SIDE_FILES = ("", "-wal", "-shm", "-journal")


class FileInUseError(JobParamError):
    """An output would replace a file in use (the API answers 409)."""

    def __init__(self, field: str, path: Path, reason: str):
        super().__init__([(field, f"{path.name} {reason}; choose another name")], status=409)


class OutputGuard:
    """Says whether a path may be written: not the database, not a bundle or model in use."""

    def __init__(self, data_dir: Path, registry: Registry, database: Path | None = None):
        self.data_dir = Path(data_dir).resolve()
        self.registry = registry
        self.database = None if database is None else Path(database).resolve()

    def _in_use(self) -> dict[Path, str]:
        """Files and folders in use -> by what."""
        used: dict[Path, str] = {}
        if self.database is not None:
            for side in SQLITE_SIDE_FILES:
                used[self.database.with_name(self.database.name + side)] = \
                    "is the annotation database"
        for run_id in self.registry.run_ids():
            try:
                run = self.registry.run(run_id)
            except (KeyError, InputError, OSError, ValueError):
                continue  # an unreadable run refers to nothing we can know of
            if run.bundle_path is not None:
                used.setdefault(run.bundle_path.resolve(),
                                f"is the capture bundle of run {run_id!r}")
            if run.model_path is not None:
                used.setdefault(run.model_path.resolve(), f"is the model of run {run_id!r}")
        return used

    def reason(self, path: Path) -> str | None:
        """Why ``path`` must not be written (it, or a folder holding it, is in use), or None."""
        path = Path(path).resolve()
        if path.name.endswith((".sqlite", ".sqlite-wal", ".sqlite-shm", ".sqlite-journal")):
            return "is an SQLite database"
        for used, why in self._in_use().items():
            if path == used or used in path.parents:
                return why if path == used else f"is inside a folder that {why[3:]}"
        return None

    def check(self, outputs: dict[str, Path]) -> None:
        """Raise FileInUseError (409) for the first output that would replace a file in use."""
        for field, path in outputs.items():
            why = self.reason(path)
            if why is not None:
                raise FileInUseError(field, Path(path), why)
