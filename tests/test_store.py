"""Annotations in SQLite: validation, a crash mid-write, concurrent writers."""

from __future__ import annotations

import json
import multiprocessing
import os
import threading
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
    assert text.splitlines()[0] == "id,run,frame,frame_end,label,note,created,updated"
    assert text.splitlines()[1].startswith('1,r,2,4,transition,"a, ""b"""')
    assert [a["run"] for a in json.loads(store.to_json())] == ["r", "s"]
