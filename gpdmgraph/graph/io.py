"""The model file ``*.gpdmgraph.npz``: a GPDM graph or a single GPDM, one format, no pickle.

Arrays: ``header`` (JSON: format, version, method, package version, K, settings, training info),
every GPDM's arrays under ``gpdm{k}_`` (see ``GPDM.to_arrays``), ``segments`` (S, 3) int
(sequence index, first, last frame; 0-based inclusive), ``segment_space`` (S,) the space of each
segment, the candidates ``candidate_pose`` (I, D), ``candidate_space`` (I,),
``candidate_frame`` (I,) (frame in its training sequence), ``candidate_latent`` (I, d),
``links`` (L, 2) (space k -> k'), and the feature spec under ``features_``. A ``--method gpdm``
model is the same file with K = 1, no candidates and no links, so the tracker loads both alike.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from gpdmgraph import __version__
from gpdmgraph.atomic import write_npz
from gpdmgraph.errors import ModelFileError
from gpdmgraph.gp import GPDM
from gpdmgraph.gp.io import header_array, parse_header, read_npz
from gpdmgraph.graph.baselines import Model, SingleGPDM
from gpdmgraph.graph.gpdm_graph import GPDMGraph
from gpdmgraph.graph.segment import Segment
from gpdmgraph.graph.spaces import Candidates, TransitionSettings
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.validate import check_array, check_int, check_number

FORMAT = "gpdmgraph-model"
VERSION = 1
SUFFIX = ".gpdmgraph.npz"


def model_arrays(model: Model, info: dict | None = None) -> dict[str, np.ndarray]:
    """Every array of a model file; ``info`` (JSON-ready) is kept in the header."""
    method = "graph" if isinstance(model, GPDMGraph) else "gpdm"
    header = {"format": FORMAT, "version": VERSION, "method": method,
              "package_version": __version__, "n_spaces": model.n_spaces,
              "latent_dim": model.latent_dim, "settings": asdict(model.settings),
              "info": info or {}}
    arrays: dict[str, np.ndarray] = {"header": header_array(header)}
    for k, g in enumerate(model.gpdms):
        arrays.update(g.to_arrays(prefix=f"gpdm{k}_"))
    arrays["segments"] = np.array([[s.sequence, s.first, s.last] for s in model.segments],
                                  dtype=np.int64).reshape(-1, 3)
    arrays["segment_space"] = np.asarray(model.segment_space, dtype=np.int64)
    D, d = model.spec.dim, model.latent_dim
    c = model.candidates if isinstance(model, GPDMGraph) else Candidates(
        np.zeros((0, D)), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, d)))
    arrays.update(candidate_pose=c.poses, candidate_space=c.space, candidate_frame=c.frame,
                  candidate_latent=c.latent)
    arrays["links"] = (model.links if isinstance(model, GPDMGraph)
                       else np.zeros((0, 2), dtype=np.int64))
    arrays.update(model.spec.to_arrays())
    return arrays


def save_model(model: Model, path: str | Path, info: dict | None = None) -> Path:
    """Write a model file atomically (temporary file in the same folder, then rename)."""
    return write_npz(path, model_arrays(model, info))


def read_header(arrays: dict[str, np.ndarray]) -> dict:
    """The checked JSON header of a model file's arrays; another format or version -> error."""
    if "header" not in arrays:
        raise ModelFileError("not a gpdmgraph model file (no 'header' field)")
    header = parse_header(arrays["header"], "header", ModelFileError)
    if header.get("format") != FORMAT:
        raise ModelFileError(f"format {header.get('format')!r} is not {FORMAT!r}")
    if header.get("version") != VERSION:
        raise ModelFileError(
            f"model file version {header.get('version')!r} (package "
            f"{header.get('package_version')!r}); this gpdmgraph {__version__} reads version "
            f"{VERSION}: retrain the model")
    if header.get("method") not in ("graph", "gpdm"):
        raise ModelFileError(f"header field 'method' is {header.get('method')!r}, "
                             "expected 'graph' or 'gpdm'")
    return header


def model_from_arrays(arrays: dict[str, np.ndarray]) -> Model:
    """Rebuild a model from :func:`model_arrays` output; bad content -> ModelFileError."""
    header = read_header(arrays)

    def get(name: str) -> np.ndarray:
        if name not in arrays:
            raise ModelFileError(f"missing field '{name}'")
        return np.asarray(arrays[name])

    K = check_int(header.get("n_spaces"), "header entry 'n_spaces'", low=1, high=10_000,
                  error=ModelFileError)
    settings_entry = header.get("settings")
    if not isinstance(settings_entry, dict):
        raise ModelFileError("header entry 'settings' must be an object")
    for key, value in settings_entry.items():
        check_number(value, f"header entry 'settings.{key}'", low=0.0, error=ModelFileError)
    try:
        settings = TransitionSettings(**settings_entry)
        spec = FeatureSpec.from_arrays(arrays)
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"bad or missing header entry or feature spec ({exc})") from exc
    _check_spec(spec, arrays)
    gpdms = [GPDM.from_arrays(arrays, prefix=f"gpdm{k}_") for k in range(K)]
    seg = check_array(get("segments"), "segments", kind="i", low=0, error=ModelFileError)
    space = check_array(get("segment_space"), "segment_space", kind="i", error=ModelFileError)
    if seg.ndim != 2 or seg.shape[1] != 3 or space.shape != (len(seg),) or \
            (len(space) and (space.min() < 0 or space.max() >= K)):
        raise ModelFileError("fields 'segments'/'segment_space': inconsistent shapes or spaces")
    segments = [Segment(int(a), int(b), int(c)) for a, b, c in seg]
    if any(g.Y_.shape[1] != spec.dim for g in gpdms):
        raise ModelFileError("GPDM pose dimension differs from the feature spec's")
    if header["method"] == "gpdm":
        if K != 1:
            raise ModelFileError(f"a 'gpdm' model has one space, this file has {K}")
        return SingleGPDM(spec, gpdms, segments, space, settings)
    c = Candidates(poses=check_array(get("candidate_pose"), "candidate_pose",
                                     error=ModelFileError),
                   space=check_array(get("candidate_space"), "candidate_space", kind="i",
                                     error=ModelFileError),
                   frame=check_array(get("candidate_frame"), "candidate_frame", kind="i",
                                     low=0, error=ModelFileError),
                   latent=check_array(get("candidate_latent"), "candidate_latent",
                                      error=ModelFileError))
    n = len(c.space)
    if (c.poses.shape != (n, spec.dim) or c.frame.shape != (n,)
            or c.latent.shape != (n, gpdms[0].latent_dim) or len(segments) != K
            or (n and (c.space.min() < 0 or c.space.max() >= K))):
        raise ModelFileError("fields 'candidate_*': inconsistent shapes or spaces")
    graph = GPDMGraph(spec, gpdms, segments, c, settings)
    links = check_array(get("links"), "links", kind="i", error=ModelFileError)
    if links.size % 2 or not np.array_equal(graph.links, links.reshape(-1, 2)):
        raise ModelFileError("field 'links' does not match the segments")
    return graph


def _check_spec(spec: FeatureSpec, arrays: dict[str, np.ndarray]) -> None:
    """The feature spec's skeleton is a tree (joint 0 the root, every parent before its
    child), with finite offsets and DOF frames, and the spec's arrays fit it."""
    skeleton = spec.skeleton
    J = len(skeleton.names)
    parents = check_array(skeleton.parents, "features_skeleton_parents", kind="i", shape=(J,),
                          error=ModelFileError)
    if J < 1 or parents[0] != -1 or np.any(parents[1:] < 0) or \
            np.any(parents[1:] >= np.arange(1, J)):
        raise ModelFileError("field 'features_skeleton_parents' is not a tree with the root "
                             "first and every parent before its child")
    check_array(skeleton.offsets, "features_skeleton_offsets", shape=(J, 3),
                error=ModelFileError)
    check_array(skeleton.axes, "features_skeleton_axes", shape=(J, 3, 3), error=ModelFileError)
    if len(skeleton.dofs) != J:
        raise ModelFileError(f"field 'features_skeleton_dofs' has {len(skeleton.dofs)} joints, "
                             f"the skeleton {J}")
    check_number(spec.fps, "field 'features_fps'", low=0.0, low_open=True, high=10000.0,
                 error=ModelFileError)
    if arrays["features_keep"].dtype.kind != "b" or spec.keep.shape != (J - 1, 3) or \
            spec.fill.shape != (J - 1, 3):
        raise ModelFileError("fields 'features_keep'/'features_fill' are not a boolean mask and "
                             "values of shape (joints - 1, 3)")
    check_array(spec.fill, "features_fill", error=ModelFileError)


def load_model(path: str | Path) -> Model:
    """A GPDMGraph or a SingleGPDM by the header's method; any bad file -> ModelFileError."""
    arrays = read_npz(path, ModelFileError)
    try:
        model = model_from_arrays(arrays)
    except ModelFileError as exc:
        raise ModelFileError(str(exc), path) from exc
    model.header_ = read_header(arrays)
    return model
