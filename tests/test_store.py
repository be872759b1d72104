"""Annotations in SQLite: validation, a crash mid-write, concurrent writers."""

from __future__ import annotations

import csv
import gc
import io
import json
import multiprocessing
import os
import re
import sqlite3
import threading
import time
from datetime import UTC, datetime
from pathlib import Path

import pytest

from app.store import AnnotationError, AnnotationStore


def test_add_update_delete_roundtrip(tmp_path: Path) -> None:
    store = AnnotationStore(tmp_path / "a.sqlite")
    a = store.add({"run": "r", "frame": 3, "label": " foot strike ", "note": "left"})
    assert (a.id, a.frame, a.frame_end, a.label) == (1, 3, None, "foot strike")
    b = store.update(a.id, {"frame_end": 7, "note": "both"})
    assert (b.frame, b.frame_end, b.note) == (3, 7, "both") and b.updated >= a.updated
    assert AnnotationStore(tmp_path / "a.sqlite").get(a.id) == b
    assert store.update(99, {"label": "x"}) is None
    assert store.delete(a.id) and not store.delete(a.id)
    assert store.list() == []


def test_opening_the_store_leaves_no_connection_open(tmp_path: Path) -> None:
    """Its files are the database alone once it is made: before, the connection that made the
    table stayed open until the garbage collector found it, so the -wal and -shm files came and
    went at random (a test comparing the data folder before and after an upload failed)."""
    gc.disable()
    try:
        AnnotationStore(tmp_path / "a.sqlite")
        assert sorted(p.name for p in tmp_path.iterdir()) == ["a.sqlite"]
    finally:
        gc.enable()


@pytest.mark.parametrize("fields", [
    {"frame": 1, "label": "x"}, {"run": "r", "frame": -2, "label": "x"},
    {"run": "r", "frame": True, "label": "x"}, {"run": "r", "frame": 1, "label": "  "},
    {"run": "r", "frame": 4, "frame_end": 3, "label": "x"},
    {"run": "r", "frame": 1, "label": "x", "extra": 1}, {"run": "", "frame": 1, "label": "x"},
])
def test_bad_fields_are_refused(tmp_path: Path, fields: dict) -> None:
    store = AnnotationStore(tmp_path / "a.sqlite")
    store.add({"run": "r", "frame": 0, "label": "keep"})
    with pytest.raises(AnnotationError):
        store.add(fields)
    with pytest.raises(AnnotationError):
        store.update(1, {"frame": 9, "frame_end": 2})
    assert [(a.frame, a.label) for a in store.list()] == [(0, "keep")]


def _crash_mid_write(path: str) -> None:
    """Insert inside a transaction and die (os._exit) before the commit."""
    store = AnnotationStore(path)
    with store._write() as db:
        db.execute("INSERT INTO annotations (run, frame, label, note, created, updated) "
                   "VALUES ('r', 5, 'half-written', '', 0, 0)")
        db.execute("UPDATE annotations SET label = 'clobbered'")
        os._exit(1)


def test_crash_mid_write_keeps_the_table(tmp_path: Path) -> None:
    path = tmp_path / "a.sqlite"
    store = AnnotationStore(path)
    store.add({"run": "r", "frame": 1, "label": "before"})
    # spawn, not fork: a child forked from a process that has used SQLite can inherit its lock
    # bookkeeping and fail with "disk I/O error" (seen once in CI); real clients are separate
    process = multiprocessing.get_context("spawn").Process(target=_crash_mid_write,
                                                           args=(str(path),))
    process.start()
    process.join(20)
    assert process.exitcode == 1
    reopened = AnnotationStore(path)
    assert [(a.frame, a.label) for a in reopened.list()] == [(1, "before")]
    assert reopened.add({"run": "r", "frame": 2, "label": "after"}).id == 2


def _writer(path: str, client: int, n: int) -> None:
    store = AnnotationStore(path)
    for i in range(n):
        store.add({"run": "r", "frame": i, "label": f"client {client}", "note": str(i)})


def test_two_clients_writing_at_once(tmp_path: Path) -> None:
    path = tmp_path / "a.sqlite"
    AnnotationStore(path)
    ctx = multiprocessing.get_context("spawn")
    processes = [ctx.Process(target=_writer, args=(str(path), c, 60)) for c in (1, 2)]
    for p in processes:
        p.start()
    threads = [threading.Thread(target=_writer, args=(str(path), 3, 30))]
    for t in threads:
        t.start()
    for p in processes:
        p.join(60)
    for t in threads:
        t.join(60)
    assert [p.exitcode for p in processes] == [0, 0]
    items = AnnotationStore(path).list()
    assert len(items) == 150 and len({a.id for a in items}) == 150
    for client, n in ((1, 60), (2, 60), (3, 30)):
        notes = sorted(int(a.note) for a in items if a.label == f"client {client}")
        assert notes == list(range(n))


def test_csv_and_json_exports(tmp_path: Path) -> None:
    store = AnnotationStore(tmp_path / "a.sqlite")
    store.add({"run": "r", "frame": 2, "frame_end": 4, "label": "transition", "note": 'a, "b"'})
    store.add({"run": "s", "frame": 0, "label": "tracking lost"})
    text = store.to_csv("r")
    assert text.splitlines()[0] == \
        "id,run,frame,frame_end,label,note,created_utc,updated_utc"
    assert text.splitlines()[1].startswith('1,r,2,4,transition,"a, ""b"""')
    assert [a["run"] for a in json.loads(store.to_json())] == ["r", "s"]


def test_csv_times_are_iso_utc_and_an_old_database_reads(tmp_path: Path) -> None:
    """The export's times are ISO 8601 UTC (they were raw seconds since 1970); a database
    written before (times as REAL seconds, the same table) reads and exports the same way."""
    path = tmp_path / "old.sqlite"
    db = sqlite3.connect(path)
    db.executescript("""CREATE TABLE annotations (
        id INTEGER PRIMARY KEY AUTOINCREMENT, run TEXT NOT NULL,
        frame INTEGER NOT NULL CHECK (frame >= 0),
        frame_end INTEGER CHECK (frame_end IS NULL OR frame_end >= frame),
        label TEXT NOT NULL CHECK (length(label) > 0), note TEXT NOT NULL DEFAULT '',
        created REAL NOT NULL, updated REAL NOT NULL);""")
    db.execute("INSERT INTO annotations (run, frame, frame_end, label, note, created, updated) "
               "VALUES ('r', 3, NULL, 'lost', '', 1797901323.75, 1797901384.0)")
    db.commit()
    db.close()
    store = AnnotationStore(path)
    rows = list(csv.DictReader(io.StringIO(store.to_csv())))
    assert rows == [{"id": "1", "run": "r", "frame": "3", "frame_end": "", "label": "lost",
                     "note": "", "created_utc": "2026-12-22T01:02:03Z",
                     "updated_utc": "2026-12-22T01:03:04Z"}]
    assert store.list()[0].created == 1797901323.75  # the API's JSON keeps the seconds
    store.add({"run": "r", "frame": 5, "label": "new"})
    stamp = list(csv.DictReader(io.StringIO(store.to_csv())))[1]["created_utc"]
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", stamp)
    assert abs(datetime.strptime(stamp, "%Y-%m-%dT%H:%M:%SZ").replace(
        tzinfo=UTC).timestamp() - time.time()) < 5
