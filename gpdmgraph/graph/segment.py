"""Segmentation of training motion into GPDMs by trial and error (the paper's Table 1).

Each training sequence is cut into clips of ``clip`` frames. Starting from one clip, the next
clip is appended and the GPDM refitted (warm-started from the previous fit, so each refit costs a
few dozen L-BFGS iterations); the merged motion is kept while every frame's reconstruction error
(Eq. 9: the Eq. 8 pose distance between the training pose and the pose of the mean prediction
sequence, Eq. 10) stays under the threshold. When a frame's error reaches it, the GPDM learned
without the added clip is output and a new segment starts at the head of that clip. A segment
never spans two training sequences.

The threshold. The paper's TH = 1.0 belongs to its own distance scale. With this project's Eq. 8
distance (half-angle quaternion logs, weights 1 near the root decaying 0.7 per level; see
``gpdmgraph.motion.distance``) two poses half a gait cycle apart are about 0.7-1.0 apart and the
same phase of two cycles 0.005-0.05; a single GPDM fitted to all of walking (07_01 + 07_02)
reconstructs with a worst frame of about 0.43, so TH = 1.0 never splits walking (it does split
gesture, whose single-GPDM worst frame is about 1.3). The default ``threshold`` = 0.05 was measured
instead: on walking, segments of one or two clips reconstruct with worst frames of 0.005-0.03
while growing 07_02 to three clips drives its worst frame to 0.26 (and 0.67 for all of it), so
0.05 keeps 07_01 whole and cuts 07_02 into three segments, as the paper's Fig. 2 and 5 describe
(a single GPDM fails on a few walking cycles of different shape; two models fix it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from gpdmgraph.errors import FitError
from gpdmgraph.gp import GPDM
from gpdmgraph.motion.distance import paired_distance
from gpdmgraph.motion.features import FeatureSpec

PAPER_THRESHOLD = 1.0
"""Table 1's TH in the paper's own distance units (see the module docstring)."""


@dataclass(frozen=True)
class SegmentSettings:
    """Settings of the Table 1 segmentation and of each segment's GPDM fit."""

    clip: int = 60
    """Frames per motion clip (the paper's 60 frames)."""

    threshold: float = 0.05
    """Eq. 9 reconstruction error every frame of a segment must stay under (module docstring)."""

    min_clip: int = 20
    """A sequence's last clip shorter than this is merged into the clip before it, so that no
    GPDM is fitted to a handful of frames."""

    latent_dim: int = 3
    """d of every segment's latent space."""

    balanced: bool = False
    """Balanced GPDMs (dynamics term weighted by lambda = D / d)."""

    max_iter: int = 40
    """L-BFGS iterations per round of each (warm-started) segment fit."""

    n_rounds: int = 2
    """Rounds of (L-BFGS, closed-form W) per segment fit."""

    seed: int = 0
    """Seed of the GPDMs' start jitter (cold and warm starts; ``GPDM.seed``); ``learn_model``
    seeds the one GPDM with it too."""


@dataclass(frozen=True)
class Segment:
    """Frames ``first..last`` (0-based, inclusive) of training sequence ``sequence``."""

    sequence: int
    first: int
    last: int

    @property
    def n_frames(self) -> int:
        return self.last - self.first + 1


@dataclass
class SegmentFit:
    """One output of the segmentation: the segment, its GPDM and its per-frame Eq. 9 error."""

    segment: Segment
    gpdm: GPDM
    errors: np.ndarray


ProgressCallback = Callable[[int, int], None]
"""``callback(frames_done, frames_total)`` after every fit."""


def clip_bounds(n_frames: int, clip: int, min_clip: int) -> list[tuple[int, int]]:
    """Clips (first, end) (end exclusive) covering ``n_frames``; a short tail joins the last."""
    if clip < 2:
        raise FitError(f"clip must be at least 2 frames, got {clip}")
    bounds = [(s, min(s + clip, n_frames)) for s in range(0, n_frames, clip)]
    if len(bounds) > 1 and bounds[-1][1] - bounds[-1][0] < min_clip:
        bounds[-2:] = [(bounds[-2][0], n_frames)]
    return bounds


def segment_sequences(
    spec: FeatureSpec,
    sequences: Sequence[np.ndarray],
    settings: SegmentSettings = SegmentSettings(),
    callback: ProgressCallback | None = None,
) -> list[SegmentFit]:
    """Table 1 on every training sequence (each (N_i, D) pose vectors); segments in order."""
    def error(gpdm: GPDM) -> np.ndarray:
        return gpdm.reconstruction_error(lambda a, b: paired_distance(spec, a, b))

    def fit(X: np.ndarray, warm: GPDM | None) -> GPDM:
        model = GPDM(latent_dim=settings.latent_dim, balanced=settings.balanced,
                     max_iter=settings.max_iter, n_rounds=settings.n_rounds, seed=settings.seed)
        return model.fit(X, warm_start=warm)

    total = sum(len(X) for X in sequences)
    done = 0
    out: list[SegmentFit] = []
    for i, X in enumerate(sequences):
        X = np.asarray(X, dtype=float)
        clips = clip_bounds(len(X), settings.clip, settings.min_clip)
        start = 0
        current: SegmentFit | None = None
        for first, end in clips:
            trial = fit(X[start:end], None if current is None else current.gpdm)
            err = error(trial)
            if current is not None and not np.all(err < settings.threshold):
                out.append(current)
                start = first
                trial = fit(X[start:end], None)
                err = error(trial)
            current = SegmentFit(Segment(i, start, end - 1), trial, err)
            done += end - first
            if callback is not None:
                callback(done, total)
        if current is not None:
            out.append(current)
    return out
