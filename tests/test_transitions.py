"""Inter-transitions that keep the motion going: timeline, selection, no freezing, root height."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gpdmgraph import datasets
from gpdmgraph.graph import GPDMGraph, SwitchingGPDM, learn_graph
from gpdmgraph.graph.continuation import build_timeline, systematic_select
from gpdmgraph.graph.segment import Segment, SegmentSettings
from gpdmgraph.motion.features import FeatureSpec


@pytest.fixture(scope="module")
def graph() -> GPDMGraph:
    """07_01 and 07_02 as captured, not levelled. Where a space's gait cycles overlap in latent
    space a few landings read as near a take's end: a particle sent from the end of 07_02 to
    its earlier cycle in the same space lands nearest a late latent point, so the phase
    (nearest training point) is ambiguous there, not the landing target; tracking the
    particles' frames would fix the phase, not done yet."""
    walk60, walk60_b = (datasets.load(name, fps=60, level=False) for name in ("07_01", "07_02"))
    spec = FeatureSpec.fit([walk60, walk60_b])
    g = learn_graph(spec, [spec.encode(walk60), spec.encode(walk60_b)],
                    SegmentSettings(max_iter=30))
    return GPDMGraph(g.spec, g.gpdms, g.segments, g.candidates,
                     replace(g.settings, landing_noise=0.0, dynamics_noise=0.0))


def test_timeline_follows_each_training_sequence_across_segments():
    segments = [Segment(0, 0, 4), Segment(1, 0, 2), Segment(0, 5, 7)]
    tl = build_timeline([5, 3, 3], segments, np.arange(3))
    # Sequence 0 runs through spaces 0 then 2; sequence 1 is space 1 alone.
    assert tl.next.tolist() == [1, 2, 3, 4, 8, 6, 7, -1, 9, 10, -1]
    assert tl.prev.tolist() == [-1, 0, 1, 2, 3, -1, 5, 6, 4, 8, 9]
    assert tl.shifted(2).tolist() == [2, 3, 4, 8, 9, 7, -1, -1, 10, -1, -1]
    with pytest.raises(ValueError, match="space 0"):
        build_timeline([4, 3, 3], segments, np.arange(3))


def test_systematic_selection_counts_follow_the_probabilities():
    rng = np.random.default_rng(0)
    groups = rng.integers(0, 4, 5000)
    p = rng.random(5000) * 0.4
    chosen = systematic_select(groups, p, rng)
    for k in range(4):
        total = p[groups == k].sum()
        assert np.floor(total) <= chosen[groups == k].sum() <= np.ceil(total)
    # Each particle is chosen with its own probability (over many draws).
    p_small = np.array([0.1, 0.5, 0.9, 0.0, 1.0])
    hits = np.mean([systematic_select(np.zeros(5, np.int64), p_small, rng)
                    for _ in range(4000)], axis=0)
    np.testing.assert_allclose(hits, p_small, atol=0.03)


def _free_run(model, frames: int, rng: np.random.Generator):
    """Every training frame as a particle, moved ``frames`` frames with the model's inter- and
    (noise-free) intra-transitions; per step, each particle's in-space latent speed relative to
    its space's training speed (NaN where it jumped)."""
    space = np.concatenate([np.full(len(g.Z_), k) for k, g in enumerate(model.gpdms)])
    z = np.vstack([g.Z_ for g in model.gpdms])
    speed = np.array([np.linalg.norm(np.diff(g.Z_, axis=0), axis=1).mean()
                      for g in model.gpdms])
    ratios = []
    for _ in range(frames):
        s2, z2, _ = model.inter_transition(space, z, model.decode(space, z), rng)
        z3 = model.intra_transition(s2, z2, rng)
        ratios.append(np.where(s2 == space, np.linalg.norm(z3 - z, axis=1) / speed[space],
                               np.nan))
        space, z = s2, z3
    return np.array(ratios)


@pytest.mark.parametrize("method", ["graph", "switching"])
def test_no_particle_freezes(graph, method):
    model = graph if method == "graph" else SwitchingGPDM.from_graph(graph)
    ratios = _free_run(model, 120, np.random.default_rng(5))
    slow = ratios[np.isfinite(ratios)] < 0.2
    assert slow.mean() < 0.01
    assert np.mean(ratios[-1][np.isfinite(ratios[-1])] < 0.2) < 0.01
    # Without inter-transitions the spaces' own dynamics do freeze past their ends (13 % of the
    # particles after 120 frames with seed 0's fit, 29 % with the unjittered start).
    frozen = GPDMGraph(graph.spec, graph.gpdms, graph.segments, graph.candidates,
                       replace(graph.settings, jump_rate=0.0, link_rate=0.0))
    still = _free_run(frozen, 120, np.random.default_rng(5))
    assert np.mean(still[-1] < 0.2) > 0.1


def test_root_height_and_tilt_stay_continuous_across_jumps(graph):
    c = graph.continuation
    inside = np.flatnonzero((c.end_target < 0) & (c.timeline.next >= 0))
    rng = np.random.default_rng(6)
    space, z = c.timeline.space[inside], c.Z[inside]
    new_space, new_z, _ = graph.inter_transition(space, z, graph.decode(space, z), rng)
    moved = np.flatnonzero(new_space != space)
    assert len(moved) > 5
    jump = graph.decode(new_space[moved], graph.intra_transition(new_space[moved],
                                                                 new_z[moved], rng))
    stay = graph.decode(space[moved], graph.intra_transition(space[moved], z[moved], rng))
    height = np.abs(jump[:, -6] - stay[:, -6])
    tilt = np.degrees(np.abs(jump[:, -5:-3] - stay[:, -5:-3]))
    assert height.mean() < 5.0 and height.max() < 20.0
    assert tilt.mean() < 3.0


def test_a_sequence_end_goes_on_where_the_motion_has_a_future(graph):
    """At a training sequence's end a particle goes on to a target with at least MIN_RUN frames
    after it (no ping-pong between the ends of two takes), an earlier cycle of its own
    sequence allowed but not its last LOOP_GAP frames."""
    from gpdmgraph.graph.continuation import LOOP_GAP, MIN_RUN

    c = graph.continuation
    tl = c.timeline
    remaining = tl.remaining()
    assert remaining[tl.next < 0].tolist() == [0] * int((tl.next < 0).sum())
    ends = np.flatnonzero(tl.next < 0)
    assert len(ends) == 2
    for e in ends:
        target = c.end_target[e]
        assert remaining[target] >= MIN_RUN
        prev = tl.prev[target]
        assert not (tl.sequence[prev] == tl.sequence[e] and tl.time[e] - tl.time[prev] < LOOP_GAP)
    # No jump of the graph or the switching baseline lands near a sequence's end.
    assert np.all(remaining[c.target_ok] >= MIN_RUN)
    rng = np.random.default_rng(2)
    sw = SwitchingGPDM.from_graph(graph, switch_probability=0.5)
    # A landing's phase is its nearest training point, ambiguous where two cycles of a space
    # overlap in latent space (see the fixture): with seed 0's fit 2 of the graph's 577 landings
    # and 1 of the switching GPDM's 6961 read as 8 frames before a take's end.
    for model in (graph, sw):
        space, z = tl.space.copy(), c.Z.copy()
        short = []
        for _ in range(40):
            s2, z2, _ = model.inter_transition(space, z, model.decode(space, z), rng)
            moved = np.flatnonzero((s2 != space) | np.any(z2 != z, axis=1))
            g = model.continuation.phase(s2[moved], z2[moved])
            short.append(remaining[g] < MIN_RUN - 1)
            space, z = s2, model.intra_transition(s2, z2, rng)
        short = np.concatenate(short)
        assert len(short) > 500 and short.mean() < 0.01


def test_the_jump_floor_sends_that_share_anywhere_and_zero_keeps_the_graph(graph):
    """With jump_floor f and no candidate jumps, about f of the particles inside a space leave
    it, spread over the other spaces; with f = 0 none leaves (the paper's graph)."""
    c = graph.continuation
    inside = np.flatnonzero((c.end_target < 0) & (c.timeline.next >= 0))
    space = np.repeat(c.timeline.space[inside], 20)
    z = np.repeat(c.Z[inside], 20, axis=0)
    for floor, share in ((0.0, 0.0), (0.3, 0.3)):
        model = GPDMGraph(graph.spec, graph.gpdms, graph.segments, graph.candidates,
                          replace(graph.settings, jump_rate=0.0, jump_floor=floor))
        s2, _, counts = model.inter_transition(space, z, model.decode(space, z),
                                               np.random.default_rng(8))
        assert np.mean(s2 != space) == pytest.approx(share, abs=0.03)
        assert counts.sum() == int((s2 != space).sum())
    assert len(np.unique(s2[s2 != space])) == graph.n_spaces


def test_the_threshold_from_the_models_own_match_costs(graph):
    """jump_threshold_median m sets the threshold to m times the model's median best match to
    another space and tau in the fixed numbers' ratio: at the m that gives 0.1 the exits are
    the fixed ones; a larger m opens exits from more frames."""
    from gpdmgraph.graph.gpdm_graph import median_best_match

    median = median_best_match(graph)
    assert 0.05 < median < 0.08      # 0.065: two walks as captured, other cycles alike
    assert graph.jump_limits == (0.1, 0.03)
    c = graph.continuation
    inside = np.flatnonzero(c.end_target < 0)
    space, z = c.timeline.space[inside], c.Z[inside]
    fixed = graph.exit_probabilities(space, z)

    def scaled(m: float) -> GPDMGraph:
        return GPDMGraph(graph.spec, graph.gpdms, graph.segments, graph.candidates,
                         replace(graph.settings, jump_threshold_median=m))

    same = scaled(0.1 / median)
    assert same.jump_limits == pytest.approx((0.1, 0.03))
    np.testing.assert_allclose(same.exit_probabilities(space, z), fixed, rtol=1e-12)
    wide = scaled(3.0 * 0.1 / median)
    assert wide.jump_limits == pytest.approx((0.3, 0.09))
    open_fixed = np.mean(fixed.max(axis=1) > 0)
    open_wide = np.mean(wide.exit_probabilities(space, z).max(axis=1) > 0)
    assert open_wide > open_fixed + 0.1
