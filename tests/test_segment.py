"""Table 1 segmentation: clips, threshold, warm starts, several sequences."""

from __future__ import annotations

import numpy as np
import pytest

from gpdmgraph.errors import FitError
from gpdmgraph.graph.segment import SegmentSettings, clip_bounds, segment_sequences
from gpdmgraph.motion.features import FeatureSpec

FAST = {"max_iter": 15, "n_rounds": 1}


@pytest.fixture(scope="module")
def walking(walk60, walk60_b):
    spec = FeatureSpec.fit([walk60, walk60_b])
    return spec, [spec.encode(walk60)[:100], spec.encode(walk60_b)[:130]]


def test_clip_bounds_cover_the_sequence_and_merge_a_short_tail():
    assert clip_bounds(158, 60, 20) == [(0, 60), (60, 120), (120, 158)]
    assert clip_bounds(130, 60, 20) == [(0, 60), (60, 130)]  # a 10-frame tail joins
    assert clip_bounds(40, 60, 20) == [(0, 40)]
    with pytest.raises(FitError):
        clip_bounds(40, 1, 1)


def _check_cover(fits, sequences):
    for i, X in enumerate(sequences):
        mine = [f.segment for f in fits if f.segment.sequence == i]
        assert mine[0].first == 0 and mine[-1].last == len(X) - 1
        for a, b in zip(mine, mine[1:], strict=False):
            assert b.first == a.last + 1
        for f in fits:
            assert len(f.gpdm.Y_) == f.segment.n_frames == len(f.errors)
            assert np.array_equal(f.gpdm.Y_, sequences[f.segment.sequence][
                f.segment.first:f.segment.last + 1])


def test_a_huge_threshold_keeps_one_segment_per_sequence(walking):
    spec, seqs = walking
    fits = segment_sequences(spec, seqs, SegmentSettings(threshold=1e9, **FAST))
    assert [(f.segment.sequence, f.segment.first, f.segment.last) for f in fits] == \
        [(0, 0, 99), (1, 0, 129)]
    _check_cover(fits, seqs)


def test_a_tiny_threshold_cuts_at_every_clip(walking):
    spec, seqs = walking
    fits = segment_sequences(spec, seqs, SegmentSettings(threshold=1e-9, **FAST))
    assert [(f.segment.sequence, f.segment.first, f.segment.last) for f in fits] == \
        [(0, 0, 59), (0, 60, 99), (1, 0, 59), (1, 60, 129)]
    _check_cover(fits, seqs)


def test_merged_segments_stay_under_the_threshold(walking):
    spec, seqs = walking
    th = 0.03
    fits = segment_sequences(spec, seqs, SegmentSettings(threshold=th, **FAST))
    _check_cover(fits, seqs)
    for f in fits:
        if f.segment.n_frames > 60:  # more than one clip: kept only under the threshold
            assert f.errors.max() < th


def test_walking_07_02_splits_into_several_segments_by_default(walk60, walk60_b):
    spec = FeatureSpec.fit([walk60, walk60_b])
    X = spec.encode(walk60_b)
    done = []
    fits = segment_sequences(spec, [X], SegmentSettings(), callback=lambda d, n: done.append(d))
    assert len(fits) >= 2
    assert done[-1] == len(X)
    # One GPDM per segment reconstructs every frame well (Eq. 9, see segment.py on the scale).
    assert max(float(f.errors.max()) for f in fits) < 0.05
