"""Short-term PCA inter-transition candidates."""

from __future__ import annotations

import numpy as np
import pytest

from gpdmgraph.graph.candidates import (
    CandidateSettings,
    body_positions,
    detect_candidates,
    extrema,
    short_term_pc1,
)
from gpdmgraph.motion.distance import pose_distance
from gpdmgraph.motion.features import FeatureSpec


def test_extrema_of_a_sine_are_its_peaks_and_valleys():
    t = np.arange(200)
    s = np.sin(2 * np.pi * t / 50)  # peaks at 12.5 + 50 n, valleys at 37.5 + 50 n
    found = extrema(s, min_separation=10)
    expected = np.array([12, 37, 62, 87, 112, 137, 162, 187])
    assert np.all(np.abs(found - expected) <= 1)


def test_min_separation_removes_jitter_extrema():
    rng = np.random.default_rng(3)
    t = np.arange(300)
    s = np.sin(2 * np.pi * t / 60) + 0.05 * rng.standard_normal(len(t))
    assert len(extrema(s, 1)) > 20  # jitter gives spurious extrema
    found = extrema(s, 12)
    interior = found[(found >= 12) & (found < len(s) - 12)]
    assert len(interior) == 10  # one peak and one valley per period
    assert np.all(np.abs(np.diff(interior) - 30) <= 6)


def test_ends_and_short_signals_give_no_extrema():
    assert extrema(np.arange(50.0), 5).size == 0
    assert extrema(np.array([1.0, 2.0]), 5).size == 0


def test_pc1_sign_is_kept_consistent_between_windows():
    rng = np.random.default_rng(0)
    t = np.arange(240)
    truth = np.sin(2 * np.pi * t / 80)
    direction = rng.standard_normal(12)
    direction /= np.linalg.norm(direction)
    positions = truth[:, None] * direction + 0.01 * rng.standard_normal((len(t), 12))
    pc1 = short_term_pc1(positions, window=31)
    # One global sign: every window's coordinate agrees with the true one, up to that sign.
    sign = np.sign(pc1 @ truth)
    centred = np.array([truth[t0] - truth[max(0, t0 - 15):t0 + 16].mean() for t0 in t])
    assert np.corrcoef(sign * pc1, centred)[0, 1] > 0.99


def test_walking_candidates_fall_once_per_half_gait_cycle(walk60):
    spec = FeatureSpec.fit([walk60])
    X = spec.encode(walk60)
    frames = detect_candidates(spec, X, CandidateSettings())
    gaps = np.diff(frames)
    assert 4 <= len(frames) <= 7  # 158 frames = about 2.4 gait cycles of about 65 frames
    assert np.all((gaps >= 20) & (gaps <= 40))  # half a cycle apart
    D = pose_distance(spec, X[frames], X[frames])
    # Same phase (two candidates apart) is close, opposite phase (next candidate) is far.
    assert np.all(np.diag(D, 2) < 0.2)
    assert np.all(np.diag(D, 1) > 0.5)


def test_body_positions_ignore_travel(walk60):
    spec = FeatureSpec.fit([walk60])
    X = spec.encode(walk60)
    P = body_positions(spec, X).reshape(len(X), -1, 3)
    # The pelvis stays over the origin while the person walks several metres.
    assert np.allclose(P[:, 0, [0, 2]], 0.0, atol=1e-6)
    assert P.shape == (len(X), spec.skeleton.n_joints, 3)


@pytest.mark.parametrize("window", [11, 41, 61])
def test_pc1_has_one_value_per_frame(walk60, window):
    spec = FeatureSpec.fit([walk60])
    pc1 = short_term_pc1(body_positions(spec, spec.encode(walk60)), window)
    assert pc1.shape == (walk60.n_frames,) and np.all(np.isfinite(pc1))
