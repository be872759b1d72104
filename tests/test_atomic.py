"""Atomic writes: the target appears whole or not at all, and nothing is left behind."""

from __future__ import annotations

import numpy as np
import pytest

from gpdmgraph.atomic import atomic_path, write_npz, write_text


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = write_text(tmp_path / "table.md", "old\n")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half of the new")
        raise RuntimeError("crash mid-write")
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.md"]


def test_npz_without_an_npz_suffix_is_written_where_asked(tmp_path):
    target = write_npz(tmp_path / "model.bin", {"a": np.arange(3)})
    with np.load(target, allow_pickle=False) as data:
        assert data["a"].tolist() == [0, 1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.bin"]
    assert target.stat().st_mode & 0o777 == 0o644


def test_a_write_that_must_not_replace_keeps_a_file_that_appeared_meanwhile(tmp_path):
    target = tmp_path / "walk.bvh"
    with pytest.raises(FileExistsError), atomic_path(target, replace=False) as tmp:
        tmp.write_text("mine")
        target.write_text("another writer's, finished first")
    assert target.read_text() == "another writer's, finished first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.bvh"]
    fresh = tmp_path / "new.bvh"
    with atomic_path(fresh, replace=False) as tmp:
        tmp.write_text("mine")
    assert fresh.read_text() == "mine" and fresh.stat().st_mode & 0o777 == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new.bvh", "walk.bvh"]
