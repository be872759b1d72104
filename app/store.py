"""Annotations in SQLite: a frame or a frame range of a run, with a label and a note.

SQLite is the embedded default (one file under the data folder). Every write is one
``BEGIN IMMEDIATE`` transaction on its own connection, so a crash mid-write leaves the table as it
was before the write, and two clients writing at once are serialised by SQLite's lock (WAL mode,
with a busy timeout) instead of failing or interleaving.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import sqlite3
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

from gpdmgraph.validate import text_problem

log = logging.getLogger(__name__)

MAX_LABEL = 80
MAX_NOTE = 2000
MAX_ID = 1024
"""Longest run id stored with an annotation."""
INT64_MAX = 2**63 - 1
FIELDS = ("id", "run", "frame", "frame_end", "label", "note", "created", "updated")
CSV_FIELDS = ("id", "run", "frame", "frame_end", "label", "note", "created_utc", "updated_utc")
"""The CSV export's columns: the times as ISO 8601 UTC text (``2026-12-22T01:02:03Z``), under
names of their own so a reader of the old export (seconds since 1970 under ``created``) fails
on the name instead of misreading the value. The database keeps seconds, as it always has."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS annotations (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    run TEXT NOT NULL,
    frame INTEGER NOT NULL CHECK (frame >= 0),
    frame_end INTEGER CHECK (frame_end IS NULL OR frame_end >= frame),
    label TEXT NOT NULL CHECK (length(label) > 0),
    note TEXT NOT NULL DEFAULT '',
    created REAL NOT NULL,
    updated REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS annotations_run ON annotations (run, frame);
"""


class AnnotationError(ValueError):
    """A malformed annotation (the message names the field)."""


@dataclass(frozen=True)
class Annotation:
    """One stored annotation; ``frame_end`` is None for a single frame (frames are 0-based)."""

    id: int
    run: str
    frame: int
    frame_end: int | None
    label: str
    note: str
    created: float
    updated: float

    def to_dict(self) -> dict:
        return asdict(self)


def validate(fields: dict, partial: bool = False) -> dict:
    """Checked copy of annotation fields (run, frame, frame_end, label, note).

    With ``partial`` only the fields given are checked (for PATCH). Raises AnnotationError.
    """
    known = {"run", "frame", "frame_end", "label", "note"}
    unknown = set(fields) - known
    if unknown:
        raise AnnotationError(f"unknown field(s) {sorted(unknown)}; allowed: {sorted(known)}")
    required = set() if partial else {"run", "frame", "label"}
    missing = required - set(fields)
    if missing:
        raise AnnotationError(f"missing field(s) {sorted(missing)}")
    out: dict = {}
    for key in ("run", "label", "note"):
        value = fields.get(key)
        if isinstance(value, str):
            problem = text_problem(value, max_len=MAX_NOTE if key == "note" else MAX_ID)
            if problem is not None:
                raise AnnotationError(f"field {key!r} {problem}")
    if "run" in fields:
        run = fields["run"]
        if not isinstance(run, str) or not run.strip():
            raise AnnotationError("field 'run' must be a non-empty string")
        out["run"] = run
    for key in ("frame", "frame_end"):
        if key in fields:
            value = fields[key]
            if value is None and key == "frame_end":
                out[key] = None
                continue
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise AnnotationError(f"field {key!r} must be an integer >= 0, got {value!r}")
            out[key] = value
    if "label" in fields:
        label = fields["label"]
        if not isinstance(label, str) or not label.strip() or len(label) > MAX_LABEL:
            raise AnnotationError(f"field 'label' must be a non-empty string of at most "
                                  f"{MAX_LABEL} characters")
        out["label"] = label.strip()
    if "note" in fields:
        note = fields["note"]
        if note is None:
            note = ""
        if not isinstance(note, str) or len(note) > MAX_NOTE:
            raise AnnotationError(f"field 'note' must be a string of at most {MAX_NOTE} "
                                  "characters")
        out["note"] = note
    return out


class AnnotationStore:
    """The annotation table in one SQLite file; safe to share between threads."""

    def __init__(self, path: str | Path, timeout_s: float = 10.0):
        self.path = Path(path)
        self.timeout_s = timeout_s
        self._listeners: list[Callable[[str, dict], None]] = []
        self.path.parent.mkdir(parents=True, exist_ok=True)
        db = self._connect()  # closed here: ``with`` only commits, and a connection is in a
        try:  # reference cycle, so it stayed open (its -wal and -shm files on disk) until a GC
            db.execute("PRAGMA journal_mode=WAL")
            db.executescript(_SCHEMA)
        finally:
            db.close()

    def subscribe(self, listener: Callable[[str, dict], None]) -> None:
        """Call ``listener(action, annotation)`` after every committed change: action is
        created, updated or deleted; a deleted one is given as it was."""
        self._listeners.append(listener)

    def _changed(self, action: str, item: Annotation) -> None:
        for listener in list(self._listeners):
            try:
                listener(action, item.to_dict())
            except Exception:  # the change is committed: a listener's bug must not undo that
                log.exception("annotation listener failed")

    def _connect(self) -> sqlite3.Connection:
        db = sqlite3.connect(self.path, timeout=self.timeout_s, isolation_level=None)
        db.row_factory = sqlite3.Row
        db.execute("PRAGMA synchronous=FULL")
        return db

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One write transaction: committed whole or rolled back whole."""
        db = self._connect()
        try:
            db.execute("BEGIN IMMEDIATE")
            try:
                yield db
            except BaseException:
                db.execute("ROLLBACK")
                raise
            db.execute("COMMIT")
        finally:
            db.close()

    def add(self, fields: dict) -> Annotation:
        """Store a new annotation (fields as in :func:`validate`); returns it with its id."""
        data = validate(fields)
        frame_end = data.get("frame_end")
        if frame_end is not None and frame_end < data["frame"]:
            raise AnnotationError("field 'frame_end' must be >= 'frame'")
        now = time.time()
        with self._write() as db:
            cursor = db.execute(
                "INSERT INTO annotations (run, frame, frame_end, label, note, created, updated) "
                "VALUES (?, ?, ?, ?, ?, ?, ?)",
                (data["run"], data["frame"], frame_end, data["label"], data.get("note", ""),
                 now, now))
            row = db.execute("SELECT * FROM annotations WHERE id = ?",
                             (cursor.lastrowid,)).fetchone()
        item = _row(row)
        self._changed("created", item)
        return item

    def get(self, annotation_id: int) -> Annotation | None:
        if not _storable_id(annotation_id):
            return None
        db = self._connect()
        try:
            row = db.execute("SELECT * FROM annotations WHERE id = ?",
                             (annotation_id,)).fetchone()
        finally:
            db.close()
        return None if row is None else _row(row)

    def list(self, run: str | None = None) -> list[Annotation]:
        """All annotations (of one run when given), by run then frame."""
        db = self._connect()
        try:
            if run is None:
                rows = db.execute("SELECT * FROM annotations ORDER BY run, frame, id").fetchall()
            else:
                rows = db.execute("SELECT * FROM annotations WHERE run = ? ORDER BY frame, id",
                                  (run,)).fetchall()
        finally:
            db.close()
        return [_row(r) for r in rows]

    def update(self, annotation_id: int, fields: dict) -> Annotation | None:
        """Change some fields; None when the id is unknown. The check and write are one
        transaction, so a concurrent edit cannot slip in between."""
        data = validate(fields, partial=True)
        if "run" in data:
            raise AnnotationError("field 'run' cannot be changed")
        if not _storable_id(annotation_id):
            return None
        with self._write() as db:
            row = db.execute("SELECT * FROM annotations WHERE id = ?",
                             (annotation_id,)).fetchone()
            if row is None:
                return None
            merged = {**dict(row), **data}
            if merged["frame_end"] is not None and merged["frame_end"] < merged["frame"]:
                raise AnnotationError("field 'frame_end' must be >= 'frame'")
            db.execute("UPDATE annotations SET frame = ?, frame_end = ?, label = ?, note = ?, "
                       "updated = ? WHERE id = ?",
                       (merged["frame"], merged["frame_end"], merged["label"], merged["note"],
                        time.time(), annotation_id))
            row = db.execute("SELECT * FROM annotations WHERE id = ?",
                             (annotation_id,)).fetchone()
        item = _row(row)
        self._changed("updated", item)
        return item

    def delete(self, annotation_id: int) -> bool:
        """Remove one annotation; False when the id is unknown."""
        if not _storable_id(annotation_id):
            return False
        with self._write() as db:
            row = db.execute("SELECT * FROM annotations WHERE id = ?",
                             (annotation_id,)).fetchone()
            if row is None:
                return False
            db.execute("DELETE FROM annotations WHERE id = ?", (annotation_id,))
        self._changed("deleted", _row(row))
        return True

    def to_csv(self, run: str | None = None) -> str:
        """The annotations as CSV text with a header row (columns :data:`CSV_FIELDS`; times
        in ISO 8601 UTC, whole seconds)."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(CSV_FIELDS)
        for item in self.list(run):
            row = item.to_dict()
            row["created"], row["updated"] = iso_utc(item.created), iso_utc(item.updated)
            writer.writerow(["" if row[k] is None else row[k] for k in FIELDS])
        return buffer.getvalue()

    def to_json(self, run: str | None = None) -> str:
        return json.dumps([a.to_dict() for a in self.list(run)], indent=1)


def iso_utc(seconds: float) -> str:
    """Seconds since 1970 as ISO 8601 UTC text to the second, e.g. ``2026-12-22T01:02:03Z``."""
    moment = datetime.fromtimestamp(seconds, tz=UTC)
    return moment.strftime("%Y-%m-%dT%H:%M:%SZ")


def _storable_id(annotation_id: object) -> bool:
    """An id SQLite can hold (a 64-bit integer): larger ones name no annotation."""
    return isinstance(annotation_id, int) and not isinstance(annotation_id, bool) and \
        -INT64_MAX - 1 <= annotation_id <= INT64_MAX


def _row(row: sqlite3.Row) -> Annotation:
    return Annotation(**{k: row[k] for k in FIELDS})
