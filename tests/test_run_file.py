"""Run files: round trip, size at 600 frames x 1000 particles, clear errors for bad files."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from gpdmgraph.errors import RunFileError
from gpdmgraph.track.filter import FrameRecord
from gpdmgraph.track.run import TrackingRun, run_paths
from gpdmgraph.track.settings import FilterSettings


class _Model:
    n_spaces = 4
    latent_dim = 3


def make_run(frames: int, particles: int, truth: bool = True, seed: int = 0) -> TrackingRun:
    rng = np.random.default_rng(seed)
    records = []
    for t in range(frames):
        w = rng.random(particles)
        records.append(FrameRecord(
            frame=t, space=rng.integers(0, 4, particles), z=rng.normal(size=(particles, 3)),
            weights=w / w.sum(), estimate_markers=rng.normal(900, 300, (15, 3)),
            estimate_pose=rng.normal(size=62), estimate_ground=rng.normal(size=2),
            estimate_heading=float(rng.normal()), ess=float(particles / 2),
            jumps=rng.integers(0, 9, (4, 4)), stage_seconds=rng.random(5) / 100))
    markers = np.stack([r.estimate_markers for r in records])
    return TrackingRun.from_records(records, FilterSettings(particles=particles), _Model(),
                                    seconds=2.0, truth_markers=markers + 10.0 if truth else None,
                                    method="graph", seed=seed, bundle="b", model_path="m")


def test_round_trip_by_either_file_name(tmp_path):
    run = make_run(12, 50)
    npz = run.save(tmp_path / "walk")
    assert npz.name == "walk.run.npz" and (tmp_path / "walk.run.json").is_file()
    for name in ("walk.run.npz", "walk.run.json", "walk"):
        loaded = TrackingRun.load(tmp_path / name)
        assert loaded.header["method"] == "graph" and loaded.header["particles"] == 50
        for key in ("estimate_markers", "particles_space", "particles_z", "jumps", "error_mm"):
            np.testing.assert_array_equal(loaded[key], run[key])
    assert loaded["particles_space"].dtype == np.int16
    assert loaded["particles_weight"].dtype == np.float32
    np.testing.assert_allclose(loaded["error_mm"], np.sqrt(300.0), rtol=1e-5)
    settings = FilterSettings.from_dict(loaded.header["settings"])
    assert settings == FilterSettings(particles=50)
    summary = json.loads((tmp_path / "walk.run.json").read_text())
    assert summary["frames"] == 12 and summary["fps"] == pytest.approx(6.0)
    assert summary["mean_error_mm"] == pytest.approx(np.sqrt(300.0), rel=1e-5)


def test_600_frames_of_1000_particles_fit_in_50_mb(tmp_path):
    npz = make_run(600, 1000).save(tmp_path / "big")
    size = npz.stat().st_size
    assert size < 50e6
    assert size > 600 * 1000 * (2 + 6 + 4)  # space, z, weight per particle are all stored


def test_a_run_without_truth_has_no_error_arrays(tmp_path):
    loaded = TrackingRun.load(make_run(5, 20, truth=False).save(tmp_path / "r"))
    assert not loaded.has_truth and "mean_error_mm" not in loaded.summary()


def test_other_version_truncated_and_foreign_files_raise_run_file_errors(tmp_path):
    npz = make_run(5, 20).save(tmp_path / "r")
    with np.load(npz, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(str(arrays["header"]))
    header["version"] = 99
    np.savez(tmp_path / "v.run.npz", **{**arrays, "header": np.array(json.dumps(header))})
    with pytest.raises(RunFileError, match=r"v\.run\.npz.*version 99"):
        TrackingRun.load(tmp_path / "v.run.npz")
    data = npz.read_bytes()
    (tmp_path / "cut.run.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(RunFileError, match=r"cut\.run\.npz.*truncated"):
        TrackingRun.load(tmp_path / "cut.run.npz")
    np.savez(tmp_path / "other.run.npz", x=np.zeros(3))
    with pytest.raises(RunFileError, match="not a gpdmgraph run"):
        TrackingRun.load(tmp_path / "other.run.npz")
    with pytest.raises(RunFileError, match="does not exist"):
        TrackingRun.load(tmp_path / "missing.run.npz")
    short = {**arrays, "ess": arrays["ess"][:3]}
    np.savez(tmp_path / "short.run.npz", **short)
    with pytest.raises(RunFileError, match="'ess' has shape"):
        TrackingRun.load(tmp_path / "short.run.npz")
    assert zipfile.is_zipfile(npz)


def test_run_paths_name_both_files(tmp_path):
    assert run_paths(tmp_path / "a.run.json") == (tmp_path / "a.run.npz", tmp_path / "a.run.json")


def test_paths_are_stored_relative_to_the_run_file(tmp_path, monkeypatch):
    (tmp_path / "data/demo/capture").mkdir(parents=True)
    monkeypatch.chdir(tmp_path)
    run = make_run(3, 10)
    run.header.update(bundle="data/demo/capture", model=str(tmp_path / "data/models/m.npz"))
    npz = run.save(Path("data/demo/walk"))
    with np.load(npz, allow_pickle=False) as data:
        stored = json.loads(str(data["header"]))
    assert (stored["bundle"], stored["model"]) == ("capture", "../models/m.npz")
    assert json.loads((tmp_path / "data/demo/walk.run.json").read_text())["bundle"] == "capture"
    monkeypatch.chdir(tmp_path / "data")
    loaded = TrackingRun.load(tmp_path / "data/demo/walk.run.npz")
    assert loaded.header["bundle"] == str(tmp_path / "data/demo/capture")
    assert loaded.header["model"] == str(tmp_path / "data/models/m.npz")
    assert "paths" not in loaded.header
