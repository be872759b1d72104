"""GPDMGraph and its baselines behind the DynamicsModel protocol."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gpdmgraph import datasets
from gpdmgraph.errors import InputError
from gpdmgraph.gp import GPDM
from gpdmgraph.graph import (
    GPDMGraph,
    SingleGPDM,
    SwitchingGPDM,
    dynamics_for,
    learn_graph,
    learn_single,
)
from gpdmgraph.graph.dynamics import DynamicsModel
from gpdmgraph.graph.segment import SegmentSettings
from gpdmgraph.motion.distance import pose_distance
from gpdmgraph.motion.features import FeatureSpec


@pytest.fixture(scope="module")
def data():
    """The first 90 frames of 07_01 and 07_02 as captured (not levelled: their floor rises 19 mm
    per metre)."""
    walk, walk_b = (datasets.load(name, fps=60, level=False) for name in ("07_01", "07_02"))
    spec = FeatureSpec.fit([walk, walk_b])
    return spec, [spec.encode(walk)[:90], spec.encode(walk_b)[:90]]


@pytest.fixture(scope="module")
def graph(data) -> GPDMGraph:
    spec, seqs = data
    # At the default threshold (0.05) whether 07_02's 90 frames split depends on the fit's start
    # (worst frames 0.016-0.044 over seeds 0-3); at 0.01 they split after the first clip for
    # every seed: 3 spaces, one link.
    return learn_graph(spec, seqs, SegmentSettings(max_iter=30, threshold=0.01))


@pytest.fixture(scope="module")
def single(data) -> SingleGPDM:
    spec, seqs = data
    return learn_single(spec, seqs, GPDM(max_iter=30, n_rounds=2))


def test_graph_structure(graph, data):
    _, seqs = data
    assert graph.n_spaces >= 3 and graph.latent_dim == 3
    assert sum(graph.frames_per_space) == 180
    c = graph.candidates
    assert len(c) >= 4 and len(set(c.space.tolist())) >= 2
    for k, t, z, x in zip(c.space, c.frame, c.latent, c.poses, strict=True):
        s = graph.segments[k]
        assert s.first <= t <= s.last
        assert np.array_equal(z, graph.gpdms[k].Z_[t - s.first])
        assert np.array_equal(x, seqs[s.sequence][t])
    # Links join consecutive segments of one sequence, never across sequences.
    for a, b in graph.links:
        sa, sb = graph.segments[a], graph.segments[b]
        assert sa.sequence == sb.sequence and sb.first == sa.last + 1


def test_all_three_implement_the_protocol(graph, single):
    for model in (graph, single, SwitchingGPDM.from_graph(graph)):
        assert isinstance(model, DynamicsModel)


def _best_exit_frame(graph):
    """A training frame (stacked index) with the highest candidate-exit probability, its
    space and latent point."""
    c = graph.continuation
    cost = graph._exits[1].min(axis=1)
    cost[c.end_target >= 0] = np.inf
    g = int(np.argmin(cost))
    return g, int(c.timeline.space[g]), c.Z[g:g + 1]


def test_jump_probability_depends_on_the_state(graph):
    g, k, z = _best_exit_frame(graph)
    p_at = graph.jump_probability(np.array([k]), z)[0]
    assert 0.1 < p_at <= graph.settings.jump_rate
    # Most frames of a walk are far from every candidate's motion: no jump there.
    c = graph.continuation
    inside = np.flatnonzero(c.end_target < 0)
    p_all = graph.jump_probability(c.timeline.space[inside], c.Z[inside])
    assert np.mean(p_all == 0) > 0.5
    # The rates come from the settings as they are (a graph whose settings change follows them).
    saved = graph.settings
    try:
        graph.settings = replace(saved, jump_rate=0.5 * saved.jump_rate)
        halved = graph.jump_probability(np.array([k]), z)[0]
    finally:
        graph.settings = saved
    assert halved == pytest.approx(0.5 * p_at, rel=1e-9)
    # The switching baseline's probability is the same everywhere inside a space.
    sw = SwitchingGPDM.from_graph(graph, switch_probability=0.1)
    both = np.array([g, inside[0]])
    assert np.array_equal(sw.jump_probability(c.timeline.space[both], c.Z[both]), [0.1, 0.1])


def test_inter_transition_moves_as_many_as_the_probabilities_say(graph):
    g, k, z = _best_exit_frame(graph)
    n = 4000
    rng = np.random.default_rng(1)
    space = np.full(n, k)
    zs = np.repeat(z, n, axis=0)
    poses = graph.decode(space, zs)
    new_space, new_z, counts = graph.inter_transition(space, zs, poses, rng)
    moved = new_space != k
    expected = graph.jump_probability(space[:1], z)[0]
    # Eq. 14: the count is n * p rounded, not a binomial draw.
    assert abs(moved.sum() - n * expected) <= 1
    assert counts.shape == (graph.n_spaces, graph.n_spaces)
    assert counts.sum() == moved.sum() and counts[k].sum() == moved.sum()
    assert np.all(np.diag(counts) == 0)
    assert np.all(np.isin(new_space[moved], graph.candidates.space.tolist()))
    assert np.array_equal(new_z[~moved], zs[~moved])
    # Same generator state, same result.
    again = graph.inter_transition(space, zs, poses, np.random.default_rng(1))
    assert np.array_equal(again[0], new_space) and np.array_equal(again[1], new_z)


def test_jumpers_land_where_the_motion_goes_on_keeping_their_offsets(graph):
    quiet = GPDMGraph(graph.spec, graph.gpdms, graph.segments, graph.candidates,
                      replace(graph.settings, landing_noise=0.0, jump_rate=1.0))
    g, k, z = _best_exit_frame(quiet)
    rng = np.random.default_rng(3)
    offsets = 0.02 * quiet._spread[k] * rng.standard_normal((50, 3))
    zs = z + offsets
    space = np.full(50, k)
    new_space, new_z, _ = quiet.inter_transition(space, zs, quiet.decode(space, zs), rng)
    moved = np.flatnonzero(new_space != k)
    assert len(moved) > 10
    # Not one shared point: each jumper keeps its own offset (scaled to the new space).
    assert len(np.unique(new_z[moved].round(9), axis=0)) == len(moved)
    c = quiet.continuation
    for p in moved[:10]:
        dest = new_space[p]
        ratio = quiet._spread[dest] / quiet._spread[k]
        base = new_z[p] - ratio * offsets[p]
        assert np.min(np.linalg.norm(c.landing[c.timeline.space == dest] - base, axis=1)) < 1e-9


def test_segment_end_links_to_the_next_frame_of_the_next_segment(graph):
    """Following the training trajectory through a link reproduces the training poses."""
    assert len(graph.links) >= 1
    a, b = graph.links[0]
    quiet = GPDMGraph(graph.spec, graph.gpdms, graph.segments, graph.candidates,
                      replace(graph.settings, landing_noise=0.0, dynamics_noise=0.0))
    n = 200
    rng = np.random.default_rng(2)
    z = np.repeat(quiet.gpdms[a].Z_[-1:], n, axis=0)
    space = np.full(n, a)
    new_space, new_z, counts = quiet.inter_transition(space, z, quiet.decode(space, z), rng)
    assert np.all(new_space == b) and counts[a, b] == n
    # One intra-transition on, the pose is the next segment's first training pose; then its
    # second, and so on: no frame skipped, and closer than staying past the end would be.
    Y_b = quiet.gpdms[b].Y_
    zb = new_z[:1]
    for t in range(3):
        zb = quiet.intra_transition(np.array([b]), zb, rng)
        err = pose_distance(quiet.spec, quiet.decode(np.array([b]), zb), Y_b[t:t + 1])[0, 0]
        assert err < 0.003, (t, err)
    stay = quiet.decode(np.array([a]), quiet.intra_transition(np.array([a]), z[:1], rng))
    assert pose_distance(quiet.spec, stay, Y_b[:1])[0, 0] > 3 * pose_distance(
        quiet.spec, quiet.decode(np.array([b]), quiet.intra_transition(
            np.array([b]), new_z[:1], rng)), Y_b[:1])[0, 0]


def test_switching_uses_the_graph_landing_rule_and_links(graph):
    sw = SwitchingGPDM.from_graph(graph, switch_probability=0.3)
    sw = SwitchingGPDM(sw.spec, sw.gpdms, sw.segments, sw.segment_space,
                       replace(sw.settings, landing_noise=0.0))
    c = sw.continuation
    inside = np.flatnonzero(c.end_target < 0)
    n = 3000
    rng = np.random.default_rng(4)
    g = inside[rng.integers(0, len(inside), n)]
    space, z = c.timeline.space[g], c.Z[g]
    new_space, new_z, counts = sw.inter_transition(space, z, sw.decode(space, z), rng)
    moved = np.flatnonzero(new_space != space)
    # Constant rate: 30 % of each space's particles, rounded (systematic selection), except
    # where no other space has a target with a future (its frames all near a sequence's end).
    p = sw.jump_probability(space, z)
    assert set(np.unique(p)) <= {0.0, 0.3}
    assert np.mean(p == 0.3) > 0.5
    for k in range(sw.n_spaces):
        mine = space == k
        assert abs((new_space[mine] != k).sum() - p[mine].sum()) <= 1
    # Uniform over the other spaces that have a target, whatever the state.
    from_0 = moved[space[moved] == 0]
    open_ = np.isfinite(c.best_in_space_cost[g[from_0]])[:, 1:]
    expected = (open_ / open_.sum(axis=1, keepdims=True)).mean(axis=0)
    share = np.bincount(new_space[from_0], minlength=sw.n_spaces)[1:] / len(from_0)
    assert np.all(np.abs(share - expected) < 0.08)
    for p in moved[:30]:
        target = c.best_in_space[g[p], new_space[p]]
        assert np.allclose(new_z[p], c.landing[target])
    assert counts.sum() == len(moved)
    # At a segment's end the switching baseline goes on through the link, as the graph does.
    a, b = graph.links[0]
    last = np.flatnonzero(c.timeline.space == a)[-1]
    s2, _, _ = sw.inter_transition(np.full(10, a), np.repeat(c.Z[last:last + 1], 10, axis=0),
                                   np.zeros((10, sw.spec.dim)), rng)
    assert np.all(s2 == b)


def test_single_gpdm_never_jumps(single):
    rng = np.random.default_rng(0)
    space, z = single.initial_particles(single.gpdms[0].Y_[10], 100, rng)
    s2, z2, counts = single.inter_transition(space, z, single.decode(space, z), rng)
    assert np.array_equal(s2, space) and np.array_equal(z2, z)
    assert counts.shape == (1, 1) and counts[0, 0] == 0
    assert np.all(single.jump_probability(space, single.decode(space, z)) == 0)


def test_initial_particles_follow_eqs_11_to_14(graph, data):
    _, seqs = data
    pose = seqs[1][30]
    seeds, p = graph.seed_weights(pose)
    assert np.isclose(p.sum(), 1.0) and len(seeds) >= 2
    # Eq. 11: under the mean distance and a local minimum along time.
    dist = pose_distance(graph.spec, pose[None], graph.training_poses())[0]
    assert np.all(dist[seeds] < dist.mean())
    # Eq. 12-13: nearer seeds weigh more, clearly so.
    order = np.argsort(dist[seeds])
    assert np.all(np.diff(p[order]) <= 1e-12)
    spread = dist[seeds].max() - dist[seeds].min()
    assert p.max() / p.min() >= np.exp(spread / (0.5 * dist[seeds].mean())) * (1 - 1e-9)
    assert p.max() / p.min() > 3
    # The frame itself is a seed (distance 0).
    assert int(np.argmin(dist)) in seeds.tolist()
    space, z = graph.initial_particles(pose, 1000, np.random.default_rng(5))
    assert space.shape == (1000,) and z.shape == (1000, 3)
    # Eq. 14: the particle count per space matches the seeds' weights.
    expected = np.bincount(graph._space_of[seeds], weights=p * 1000, minlength=graph.n_spaces)
    assert np.all(np.abs(np.bincount(space, minlength=graph.n_spaces) - expected) <= len(seeds))
    again = graph.initial_particles(pose, 1000, np.random.default_rng(5))
    assert np.array_equal(again[1], z)


def test_intra_transition_and_decode_per_space(graph):
    rng = np.random.default_rng(7)
    space = np.array([0, 1, 2, 0, 1, 2])
    z = np.vstack([graph.gpdms[k].Z_[5] for k in space])
    calm = GPDMGraph(graph.spec, graph.gpdms, graph.segments, graph.candidates,
                     replace(graph.settings, dynamics_noise=0.0))
    nxt = calm.intra_transition(space, z, rng)
    for j, k in enumerate(space):
        assert np.allclose(nxt[j], graph.gpdms[k].predict_next(z[j:j + 1])[0][0])
    noisy = graph.intra_transition(space, z, rng)
    assert not np.allclose(noisy, nxt) and np.all(np.abs(noisy - nxt) < 1.0)
    poses = graph.decode(space, z)
    assert poses.shape == (6, graph.spec.dim)
    for j, k in enumerate(space):
        assert np.allclose(poses[j], graph.gpdms[k].predict_pose(z[j:j + 1])[0][0])


def test_dynamics_for_checks_the_method(graph, single):
    assert dynamics_for(graph, "graph") is graph
    assert isinstance(dynamics_for(graph, "switching", 0.2), SwitchingGPDM)
    assert dynamics_for(graph, "switching", 0.2).settings.switch_probability == 0.2
    assert dynamics_for(single, "gpdm") is single
    with pytest.raises(InputError, match="--method gpdm"):
        dynamics_for(graph, "gpdm")
    with pytest.raises(InputError, match="--method graph"):
        dynamics_for(single, "switching")
    with pytest.raises(InputError):
        dynamics_for(graph, "nonsense")
    with pytest.raises(InputError):
        SwitchingGPDM.from_graph(graph, switch_probability=1.5)


def test_graph_reconstructs_better_than_one_gpdm(graph, single):
    assert graph.reconstruction_errors().mean() < single.reconstruction_errors().mean()
    assert graph.reconstruction_error_mm().shape == (180,)


def test_learn_model_refuses_an_unknown_method_or_no_motions(walk60):
    from gpdmgraph.errors import InputError
    from gpdmgraph.graph import learn_model

    with pytest.raises(InputError, match="unknown training method 'switching'"):
        learn_model([walk60], "switching")
    with pytest.raises(InputError, match="at least one"):
        learn_model([], "graph")
