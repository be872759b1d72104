"""What each filter stage did, from the particles before and after it (no viser, no model)."""

from __future__ import annotations

import numpy as np
import pytest

from app.explain import explain_stage, jump_arrows
from gpdmgraph.track.filter import ParticleState


def _state(space, z, weights=None, ground=None, markers=None) -> ParticleState:
    space = np.asarray(space)
    p = len(space)
    return ParticleState(
        space=space, z=np.asarray(z, float), ground=np.zeros((p, 2)) if ground is None
        else np.asarray(ground, float), heading=np.zeros(p), speed=np.ones(p),
        poses=np.zeros((p, 4)), markers=np.zeros((p, 15, 3)) if markers is None
        else np.asarray(markers, float),
        weights=np.full(p, 1.0 / p) if weights is None else np.asarray(weights, float))


def test_likelihood_and_resampling() -> None:
    w = np.array([0.7, 0.1, 0.1, 0.1])
    before = _state([0, 0, 1, 1], np.arange(8.0).reshape(4, 2))
    after = _state([0, 0, 1, 1], np.arange(8.0).reshape(4, 2), weights=w)
    e = explain_stage("likelihood", before, after)
    assert e.numbers["ess"] == pytest.approx(1 / 0.52)
    assert e.numbers["top_times_uniform"] == pytest.approx(2.8)
    # resampled: three copies of particle 0 and one of particle 2
    z = np.array([[0, 1], [0, 1], [0, 1], [4, 5.0]])
    e = explain_stage("resampling", after, _state([0, 0, 0, 1], z))
    assert e.numbers == {"ess_before": pytest.approx(1 / 0.52), "ess_after": pytest.approx(4.0),
                         "distinct": 2.0}
    assert "2 distinct particles survived (2 copies)" in e.lines[1]


def test_inter_transition_counts_jumps_by_pair() -> None:
    z = np.zeros((6, 2))
    before = _state([0, 0, 0, 1, 1, 2], z)
    after = _state([1, 1, 0, 2, 1, 0], z + 1)
    e = explain_stage("inter_transition", before, after)
    assert e.jumps == [(0, 1, 2), (1, 2, 1), (2, 0, 1)]
    assert e.numbers["jumped"] == 4 and e.jumped.tolist() == [0, 1, 3, 5]
    assert "4 of 6 particles jumped" in e.lines[0] and "0 → 1: 2" in e.lines[0]
    quiet = explain_stage("inter_transition", before, before)
    assert quiet.jumps == [] and quiet.lines[1] == "every particle stayed in its space"
    # particles 0 and 3 were at their space's last frame: they went on through its link
    linked = explain_stage("inter_transition", before, after,
                           at_end=np.array([True, False, False, True, False, True]))
    assert linked.numbers == {"jumped": 4.0, "through_links": 3.0}
    assert linked.lines[1] == "3 of them went on through a link at their space's end, 1 by a " \
                              "candidate's jump"
    assert "through_links" not in e.numbers and len(e.lines) == 2


def test_intra_transition_and_mapping_measure_moves_and_spread() -> None:
    before = _state([0, 0], [[0, 0], [1, 1.0]])
    after = _state([0, 0], [[0.3, 0.4], [1, 1.0]], ground=[[30, 40], [0, 0]])
    e = explain_stage("intra_transition", before, after)
    assert e.numbers["latent_median"] == pytest.approx(0.25)
    assert e.numbers["latent_max"] == pytest.approx(0.5)
    assert e.numbers["ground_mean_mm"] == pytest.approx(25.0)
    assert "relocated" not in e.numbers and len(e.lines) == 2
    lost = explain_stage("intra_transition", before, after, relocated=np.array([1]),
                         search=2000)
    assert lost.numbers["relocated"] == 1.0
    assert lost.lines[2] == ("the body looked lost: 1 of 2 particles were relocated, each "
                             "given one of 2000 training poses at new roots, drawn by how "
                             "well it fits the frame just seen")
    root_only = explain_stage("intra_transition", before, after, relocated=np.array([0, 1]))
    assert root_only.lines[2].endswith("2 of 2 particles were relocated, each given a new "
                                       "heading and ground position")
    markers = np.zeros((2, 15, 3))
    markers[0, :, 0] = 10.0
    markers[1, :, 0] = -10.0
    e = explain_stage("mapping", before, _state([0, 0], before.z, markers=markers))
    assert e.numbers["pose_spread_mm"] == pytest.approx(10.0)
    assert e.numbers["markers_moved_mm"] == pytest.approx(10.0)


def test_jump_arrows_point_from_start_to_end() -> None:
    start = np.array([[0.0, 0, 0], [1, 1, 1]])
    end = np.array([[1.0, 0, 0], [1, 1, 3]])
    seg = jump_arrows(start, end, head=0.1)
    assert seg.shape == (6, 2, 3)
    np.testing.assert_allclose(seg[:2, 0], start)
    np.testing.assert_allclose(seg[:2, 1], end)
    # barbs start at the tip and lean back along the shaft
    np.testing.assert_allclose(seg[2:, 0], np.concatenate([end, end]))
    assert np.all(seg[2, 1, 0] < 1.0) and np.all(seg[4, 1, 0] < 1.0)
    np.testing.assert_allclose(np.linalg.norm(seg[2, 1] - seg[4, 1]), 0.1, rtol=1e-5)
