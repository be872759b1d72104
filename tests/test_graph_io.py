"""The model file: exact round trip, one loader for both methods, clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gpdmgraph.errors import ModelFileError
from gpdmgraph.gp import GPDM
from gpdmgraph.graph import GPDMGraph, SingleGPDM, learn_graph, learn_single
from gpdmgraph.graph.io import load_model, model_arrays, save_model
from gpdmgraph.graph.segment import SegmentSettings
from gpdmgraph.motion.features import FeatureSpec


@pytest.fixture(scope="module")
def models(walk60, walk60_b):
    spec = FeatureSpec.fit([walk60, walk60_b])
    seqs = [spec.encode(walk60)[:80], spec.encode(walk60_b)[:90]]
    graph = learn_graph(spec, seqs, SegmentSettings(max_iter=15, n_rounds=1))
    single = learn_single(spec, seqs, GPDM(max_iter=15, n_rounds=1))
    return graph, single


def _same_arrays(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for name in a:
        assert a[name].dtype == b[name].dtype or name.endswith("header"), name
        assert np.array_equal(a[name], b[name]), name


def test_graph_round_trip_is_exact(models, tmp_path):
    graph, _ = models
    path = save_model(graph, tmp_path / "walk.gpdmgraph.npz", {"note": "x"})
    loaded = load_model(path)
    assert isinstance(loaded, GPDMGraph)
    _same_arrays(model_arrays(graph), model_arrays(loaded))
    assert loaded.header_["method"] == "graph" and loaded.header_["info"] == {"note": "x"}
    assert loaded.segments == graph.segments and loaded.settings == graph.settings
    rng = np.random.default_rng(0)
    space = rng.integers(0, graph.n_spaces, 50)
    z = rng.standard_normal((50, 3))
    assert np.array_equal(loaded.decode(space, z), graph.decode(space, z))
    assert np.array_equal(loaded.intra_transition(space, z, np.random.default_rng(1)),
                          graph.intra_transition(space, z, np.random.default_rng(1)))
    assert np.array_equal(loaded.exit_probabilities(space, z), graph.exit_probabilities(space, z))
    assert [p.name for p in tmp_path.iterdir()] == ["walk.gpdmgraph.npz"]  # no temp file left


def test_single_gpdm_uses_the_same_file(models, tmp_path):
    _, single = models
    loaded = load_model(save_model(single, tmp_path / "one.gpdmgraph.npz"))
    assert isinstance(loaded, SingleGPDM) and loaded.n_spaces == 1
    _same_arrays(model_arrays(single), model_arrays(loaded))


def _rewrite(path, out, **changes):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(str(arrays["header"][()]))
    header.update(changes)
    arrays["header"] = np.array(json.dumps(header))
    np.savez(out, **arrays)


def test_another_version_or_format_is_a_clear_error(models, tmp_path):
    graph, _ = models
    path = save_model(graph, tmp_path / "g.gpdmgraph.npz")
    _rewrite(path, tmp_path / "v2.npz", version=2)
    with pytest.raises(ModelFileError, match=r"v2\.npz.*version 2"):
        load_model(tmp_path / "v2.npz")
    _rewrite(path, tmp_path / "fmt.npz", format="something-else")
    with pytest.raises(ModelFileError, match="fmt.npz.*format"):
        load_model(tmp_path / "fmt.npz")
    _rewrite(path, tmp_path / "m.npz", method="lstm")
    with pytest.raises(ModelFileError, match="method"):
        load_model(tmp_path / "m.npz")


def test_truncated_corrupt_or_incomplete_files_are_clear_errors(models, tmp_path):
    graph, _ = models
    path = save_model(graph, tmp_path / "g.gpdmgraph.npz")
    data = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match="cut.npz"):
        load_model(tmp_path / "cut.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a model at all")
    with pytest.raises(ModelFileError, match="junk.npz"):
        load_model(tmp_path / "junk.npz")
    with pytest.raises(ModelFileError, match="missing.npz"):
        load_model(tmp_path / "missing.npz")
    arrays = model_arrays(graph)
    del arrays["candidate_latent"]
    np.savez(tmp_path / "part.npz", **arrays)
    with pytest.raises(ModelFileError, match="part.npz.*candidate_latent"):
        load_model(tmp_path / "part.npz")
    arrays = model_arrays(graph)
    arrays["candidate_space"] = arrays["candidate_space"] + 100
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ModelFileError, match="bad.npz.*candidate"):
        load_model(tmp_path / "bad.npz")
