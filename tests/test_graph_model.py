"""GPDMGraph and its baselines behind the DynamicsModel protocol."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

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
def data(walk60, walk60_b):
    spec = FeatureSpec.fit([walk60, walk60_b])
    return spec, [spec.encode(walk60)[:90], spec.encode(walk60_b)[:90]]


@pytest.fixture(scope="module")
def graph(data) -> GPDMGraph:
    spec, seqs = data
    return learn_graph(spec, seqs, SegmentSettings(max_iter=30))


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


def _other_space_candidate(graph):
    """A candidate index i and a space k != its space."""
    i = 0
    k = (int(graph.candidates.space[i]) + 1) % graph.n_spaces
    return i, k


def test_jump_probability_depends_on_the_state(graph, data):
    _, seqs = data
    i, k = _other_space_candidate(graph)
    at_candidate = graph.candidates.poses[i:i + 1]
    # Mid-way between two consecutive candidates of sequence 0, a particle in space 0 (whose
    # segment has no link out: sequence 0 is one segment).
    frames = np.sort(graph.candidates.frame[graph.candidates.space == 0])
    mid = (frames[1] + frames[2]) // 2
    midway = seqs[0][mid:mid + 1]
    p_at = graph.jump_probability(np.array([k]), at_candidate)[0]
    p_mid = graph.jump_probability(np.array([0]), midway)[0]
    assert p_at > 0.25
    assert p_mid < 0.02 * p_at
    # The rates come from the settings as they are (a graph whose settings change follows them).
    saved = graph.settings
    try:
        graph.settings = replace(saved, jump_rate=0.5 * saved.jump_rate)
        halved = graph.jump_probability(np.array([k]), at_candidate)[0]
    finally:
        graph.settings = saved
    assert halved == pytest.approx(0.5 * p_at, rel=0.05)
    # The switching baseline's probability is the same everywhere.
    sw = SwitchingGPDM.from_graph(graph, switch_probability=0.1)
    poses = np.vstack([at_candidate, midway])
    assert np.array_equal(sw.jump_probability(np.array([k, 0]), poses), [0.1, 0.1])


def test_inter_transition_follows_the_probabilities(graph):
    i, k = _other_space_candidate(graph)
    n = 4000
    rng = np.random.default_rng(1)
    space = np.full(n, k)
    z = np.zeros((n, graph.latent_dim))
    poses = np.repeat(graph.candidates.poses[i:i + 1], n, axis=0)
    new_space, new_z, counts = graph.inter_transition(space, z, poses, rng)
    moved = new_space != k
    expected = graph.jump_probability(space[:1], poses[:1])[0]
    assert abs(moved.mean() - expected) < 4 * np.sqrt(expected * (1 - expected) / n)
    assert counts.shape == (graph.n_spaces, graph.n_spaces)
    assert counts.sum() == moved.sum() and counts[k].sum() == moved.sum()
    assert np.all(np.diag(counts) == 0)
    # Jumpers land near the latent point of an exit in their new space.
    assert np.all(np.isin(new_space[moved], graph.candidates.space.tolist()
                          + graph.links[:, 1].tolist()))
    assert np.array_equal(new_z[~moved], z[~moved])
    # Same generator state, same result.
    again = graph.inter_transition(space, z, poses, np.random.default_rng(1))
    assert np.array_equal(again[0], new_space) and np.array_equal(again[1], new_z)


def test_segment_end_links_to_the_next_segment(graph):
    assert len(graph.links) >= 1
    a, b = graph.links[0]
    quiet = replace(graph.settings, jump_rate=0.0, landing_noise=0.0)
    g = GPDMGraph(graph.spec, graph.gpdms, graph.segments, graph.candidates, quiet)
    n = 2000
    poses = np.repeat(g.gpdms[a].Y_[-1:], n, axis=0)
    new_space, new_z, counts = g.inter_transition(np.full(n, a), np.zeros((n, 3)), poses,
                                                  np.random.default_rng(2))
    moved = new_space != a
    assert moved.mean() > 0.5 and counts[a, b] == moved.sum()
    assert np.all(new_space[moved] == b)
    assert np.allclose(new_z[moved], g.gpdms[b].Z_[0])


def test_switching_lands_on_the_nearest_training_point(graph):
    sw = SwitchingGPDM.from_graph(graph, switch_probability=0.3)
    sw = SwitchingGPDM(sw.spec, sw.gpdms, sw.segments, sw.segment_space,
                       replace(sw.settings, landing_noise=0.0))
    n = 3000
    rng = np.random.default_rng(4)
    space = np.zeros(n, dtype=np.int64)
    z = graph.gpdms[0].Z_[rng.integers(0, 90, n)]
    poses = sw.decode(space, z)
    new_space, new_z, counts = sw.inter_transition(space, z, poses, rng)
    moved = np.flatnonzero(new_space != 0)
    assert abs(len(moved) / n - 0.3) < 0.04
    # Uniform over the other spaces.
    share = np.bincount(new_space[moved], minlength=sw.n_spaces)[1:] / len(moved)
    assert np.all(np.abs(share - 1 / (sw.n_spaces - 1)) < 0.06)
    for p in moved[:20]:
        g = sw.gpdms[new_space[p]]
        nearest = np.argmin(pose_distance(sw.spec, poses[p:p + 1], g.Y_)[0])
        assert np.array_equal(new_z[p], g.Z_[nearest])
    assert counts.sum() == len(moved)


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
    # Eq. 12-13: nearer seeds weigh more.
    order = np.argsort(dist[seeds])
    assert np.all(np.diff(p[order]) <= 1e-12)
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
