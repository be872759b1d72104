"""``gpdmgraph train``, ``inspect`` and ``experiment reconstruction`` from the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gpdmgraph.cli import main
from gpdmgraph.graph import GPDMGraph, SingleGPDM
from gpdmgraph.graph.io import load_model


def _run(capsys, argv) -> dict:
    assert main(argv + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def graph_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("train") / "walk.gpdmgraph.npz"
    argv = ["train", "07_01", "07_02", "--frames", "1:100", "--method", "graph",
            "--iterations", "20", "--out", str(path)]
    assert main(argv) == 0
    return path


def test_train_graph_prints_segments_candidates_and_time(graph_file, capsys, tmp_path):
    out = tmp_path / "again.gpdmgraph.npz"
    result = _run(capsys, ["train", "07_01", "07_02", "--frames", "1:100", "--method", "graph",
                           "--iterations", "20", "--out", str(out)])
    for key in ("method", "segments", "candidates", "frames", "seconds",
                "reconstruction_error_mm", "segment_ranges", "candidate_frames"):
        assert key in result
    assert result["method"] == "graph" and result["frames"] == 200
    assert result["segments"] >= 2 and result["candidates"] >= 4
    assert {r[0] for r in result["segment_ranges"]} == {1, 2}
    assert 0 < result["reconstruction_error_mm"] < 30
    model = load_model(out)
    assert isinstance(model, GPDMGraph) and model.n_spaces == result["segments"]
    # The same data and settings learn the same graph.
    first = load_model(graph_file)
    assert np.array_equal(first.candidates.latent, model.candidates.latent)


def test_jump_floor_is_saved_with_the_graph_and_zero_is_the_papers_graph(graph_file, capsys,
                                                                         tmp_path):
    assert load_model(graph_file).settings.jump_floor == 0.0
    out = tmp_path / "floor.gpdmgraph.npz"
    _run(capsys, ["train", "07_01", "07_02", "--frames", "1:100", "--method", "graph",
                  "--iterations", "20", "--jump-floor", "0.1", "--out", str(out)])
    floor, paper = load_model(out), load_model(graph_file)
    assert floor.settings.jump_floor == 0.1
    # Only how particles leave a space differs: the spaces and candidates are the same.
    assert np.array_equal(floor.candidates.latent, paper.candidates.latent)
    for bad in ("1.5", "-0.1", "nan"):
        assert main(["train", "07_01", "--method", "graph", "--jump-floor", bad,
                     "--out", str(tmp_path / "x.gpdmgraph.npz")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--jump-floor" in err[0]


def test_train_gpdm_writes_a_single_gpdm_model(capsys, tmp_path):
    out = tmp_path / "one.gpdmgraph.npz"
    result = _run(capsys, ["train", "07_01", "--frames", "1:80", "--method", "gpdm",
                           "--iterations", "20", "--out", str(out)])
    assert result["method"] == "gpdm" and result["segments"] == 1
    assert result["candidates"] == 0 and result["iterations"] > 0
    assert isinstance(load_model(out), SingleGPDM)


def test_inspect_prints_the_graph(graph_file, capsys):
    result = _run(capsys, ["inspect", str(graph_file)])
    model = load_model(graph_file)
    assert result["method"] == "graph" and result["spaces"] == model.n_spaces
    assert result["frames_per_space"] == model.frames_per_space
    assert sum(result["frames_per_space"]) == 200
    assert len(result["candidates"]) == len(model.candidates)
    assert result["links"] == model.links.tolist()
    assert result["segments"][0][:2] == [1, 1]


def test_bad_input_is_one_line_and_status_2(capsys, tmp_path):
    bad = tmp_path / "cut.gpdmgraph.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    assert main(["inspect", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cut.gpdmgraph.npz" in err[0]
    assert main(["train", "07_01", "--method", "graph", "--threshold", "0",
                 "--out", str(tmp_path / "x.npz")]) == 2
    assert "--threshold" in capsys.readouterr().err


def test_experiment_has_a_reconstruction_subcommand():
    from gpdmgraph.cli import build_parser

    args = build_parser().parse_args(["experiment", "reconstruction", "--out", "x",
                                      "--protocols", "walking"])
    assert args.protocols == ["walking"] and callable(args.func)


def test_experiment_reconstruction_writes_table_and_pictures(monkeypatch, capsys, tmp_path,
                                                             walk60, walk60_b):
    from gpdmgraph.experiments import reconstruction
    from gpdmgraph.gp import GPDM
    from gpdmgraph.graph import learn_graph, learn_single
    from gpdmgraph.graph.segment import SegmentSettings
    from gpdmgraph.motion.features import FeatureSpec

    def small(name):  # the real protocols take about 20 s; the same code on 2 x 70 frames
        spec = FeatureSpec.fit([walk60, walk60_b])
        seqs = [spec.encode(walk60)[:70], spec.encode(walk60_b)[:70]]
        graph = learn_graph(spec, seqs, SegmentSettings(max_iter=40))
        single = learn_single(spec, seqs, GPDM(max_iter=40, n_rounds=2))
        return reconstruction.ProtocolResult(name, spec, [70, 70], graph, single, 0.1, 0.2)

    monkeypatch.setattr(reconstruction, "run_protocol", small)
    result = _run(capsys, ["experiment", "reconstruction", "--out", str(tmp_path),
                           "--protocols", "walking"])
    rows = {r["method"]: r for r in result["rows"]}
    assert set(rows) == {"gpdm", "graph"}
    assert rows["graph"]["mean_error"] < rows["gpdm"]["mean_error"]
    assert np.isclose(rows["graph"]["percent_of_gpdm"],
                      100 * rows["graph"]["mean_error"] / rows["gpdm"]["mean_error"])
    table = (tmp_path / "reconstruction.md").read_text()
    assert "| walking | 140 | graph |" in table
    assert f"numpy {np.__version__}" in table and "Made on " in table
    for name in ("reconstruction_errors.png", "reconstruction_candidates.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
