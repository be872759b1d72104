"""Learning a GPDM graph (Table 1 segmentation + short-term PCA candidates) or one GPDM."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from gpdmgraph.errors import InputError
from gpdmgraph.gp import GPDM
from gpdmgraph.graph.baselines import Model, SingleGPDM
from gpdmgraph.graph.candidates import CandidateSettings, detect_candidates
from gpdmgraph.graph.gpdm_graph import GPDMGraph
from gpdmgraph.graph.segment import Segment, SegmentSettings, segment_sequences
from gpdmgraph.graph.spaces import Candidates, TransitionSettings
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.motion.motion import Motion


def learn_graph(
    spec: FeatureSpec,
    sequences: Sequence[np.ndarray],
    segment_settings: SegmentSettings | None = None,
    candidate_settings: CandidateSettings | None = None,
    settings: TransitionSettings = TransitionSettings(),
    callback: Callable[[int, int], None] | None = None,
) -> GPDMGraph:
    """Segment (Table 1), detect candidates per sequence (short-term PCA), build the graph."""
    start = time.perf_counter()
    segment_settings = segment_settings or SegmentSettings()
    candidate_settings = candidate_settings or CandidateSettings()
    sequences = [np.asarray(X, dtype=float) for X in sequences]
    fits = segment_sequences(spec, sequences, segment_settings, callback)
    segments = [f.segment for f in fits]
    poses, spaces, frames, latents = [], [], [], []
    for i, X in enumerate(sequences):
        for t in detect_candidates(spec, X, candidate_settings):
            k = next(k for k, s in enumerate(segments)
                     if s.sequence == i and s.first <= t <= s.last)
            poses.append(X[t])
            spaces.append(k)
            frames.append(int(t))
            latents.append(fits[k].gpdm.Z_[t - segments[k].first])
    d = segment_settings.latent_dim
    candidates = Candidates(
        poses=np.array(poses, dtype=float).reshape(-1, spec.dim),
        space=np.array(spaces, dtype=np.int64), frame=np.array(frames, dtype=np.int64),
        latent=np.array(latents, dtype=float).reshape(-1, d))
    graph = GPDMGraph(spec, [f.gpdm for f in fits], segments, candidates, settings)
    graph.learn_seconds_ = time.perf_counter() - start
    return graph


def learn_single(
    spec: FeatureSpec,
    sequences: Sequence[np.ndarray],
    gpdm: GPDM | None = None,
    settings: TransitionSettings = TransitionSettings(),
    seed: int = 0,
) -> SingleGPDM:
    """One GPDM on all training sequences (default: 100 iterations x 3 rounds, d = 3, its start
    jittered with ``seed``)."""
    start = time.perf_counter()
    sequences = [np.asarray(X, dtype=float) for X in sequences]
    model = (gpdm or GPDM(latent_dim=3, max_iter=100, n_rounds=3, seed=seed)).fit(sequences)
    segments = [Segment(i, 0, len(X) - 1) for i, X in enumerate(sequences)]
    single = SingleGPDM(spec, [model], segments, np.zeros(len(segments)), settings)
    single.learn_seconds_ = time.perf_counter() - start
    return single



METHODS = ("graph", "gpdm")
"""What ``learn_model`` learns: a GPDM graph, or one GPDM on all the training data."""


def learn_model(
    motions: Sequence[Motion],
    method: str,
    segment_settings: SegmentSettings | None = None,
    callback: Callable[[int, int], None] | None = None,
    settings: TransitionSettings = TransitionSettings(),
) -> Model:
    """Fit the pose-vector layout to training motions (each its own sequence) and learn a
    model of them with the default settings (``segment_settings.seed`` seeds the fits' starts,
    the one GPDM's too) and the transition ``settings``; ``callback(done, total)`` follows a
    graph's segmentation."""
    if method not in METHODS:
        raise InputError(f"unknown training method {method!r}; expected graph or gpdm")
    if not motions:
        raise InputError("training needs at least one mocap sequence")
    spec = FeatureSpec.fit(list(motions))
    sequences = [spec.encode(m) for m in motions]
    if method == "gpdm":
        return learn_single(spec, sequences, settings=settings,
                            seed=(segment_settings or SegmentSettings()).seed)
    return learn_graph(spec, sequences, segment_settings, settings=settings, callback=callback)
