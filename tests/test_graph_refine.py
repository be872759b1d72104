"""Landing refinement: a jumper's latent point moved so that its next pose continues its own."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gpdmgraph import datasets
from gpdmgraph.graph import GPDMGraph, SwitchingGPDM, learn_graph
from gpdmgraph.graph.refine import next_pose, refine
from gpdmgraph.graph.segment import SegmentSettings
from gpdmgraph.motion.distance import paired_distance
from gpdmgraph.motion.features import FeatureSpec


@pytest.fixture(scope="module")
def graph() -> GPDMGraph:
    """The first 90 frames of 07_01 and 07_02 as captured, segmented at threshold 0.01 (3
    spaces and a link for every seed, see tests/test_graph_model.py), landing and dynamics
    noise off."""
    walk, walk_b = (datasets.load(name, fps=60, level=False) for name in ("07_01", "07_02"))
    spec = FeatureSpec.fit([walk, walk_b])
    g = learn_graph(spec, [spec.encode(walk)[:90], spec.encode(walk_b)[:90]],
                    SegmentSettings(max_iter=30, threshold=0.01))
    return GPDMGraph(g.spec, g.gpdms, g.segments, g.candidates,
                     replace(g.settings, landing_noise=0.0, dynamics_noise=0.0))


def _cost(gpdm, z, goal, w):
    r = (next_pose(gpdm, z) - goal) * w
    return (r * r).sum(axis=1)


def test_refine_finds_the_point_whose_next_pose_is_the_goal(graph):
    gpdm, w = graph.gpdms[0], graph._refine_weights
    spread = float(graph._spread[0])
    rng = np.random.default_rng(0)
    truth = gpdm.Z_[5:-5:3]
    goal = next_pose(gpdm, truth)
    start = truth + 0.3 * spread * rng.standard_normal(truth.shape)
    out = refine(gpdm, start, goal, w, spread, 4)
    before, after = _cost(gpdm, start, goal, w), _cost(gpdm, out, goal, w)
    assert np.all(after <= before)                      # never worse, point by point
    assert np.median(after) < 0.05 * np.median(before)
    # From the goal's own point it stays there; no steps, no change.
    assert np.allclose(refine(gpdm, truth, goal, w, spread, 3), truth, atol=1e-3 * spread)
    assert np.array_equal(refine(gpdm, start, goal, w, spread, 0), start)
    assert refine(gpdm, start[:0], goal[:0], w, spread, 3).shape == (0, start.shape[1])


def test_refine_weights_follow_eq_8_and_the_height_setting(graph):
    w = graph._refine_weights
    spec = graph.spec
    root = spec.dim - 6
    assert w[root] == pytest.approx(1.0 / graph.settings.refine_height_mm)
    assert np.all(w[root + 3:] == 0)                     # root velocities do not count
    assert np.allclose(w[root + 1:root + 3], 0.5)        # tilt weighs 1 in Eq. 8
    assert np.all((w[:root] > 0) & (w[:root] <= 0.5 + 1e-12))


def _jumps(model, rng_seed: int):
    """Every training frame inside a space (not at its end), 20 copies each, one
    inter-transition: (phases, spaces, latent points, new spaces, new latent points)."""
    c = model.continuation
    inside = np.flatnonzero(c.end_target < 0)
    g = np.repeat(inside, 20)
    space, z = c.timeline.space[g], c.Z[g]
    new_space, new_z, _ = model.inter_transition(space, z, model.decode(space, z),
                                                 np.random.default_rng(rng_seed))
    return g, space, z, new_space, new_z


@pytest.mark.parametrize("method", ["graph", "switching"])
def test_refined_jumps_continue_the_particles_own_motion(graph, method):
    base = graph if method == "graph" else SwitchingGPDM.from_graph(graph, 0.2)
    on = replace(base.settings, landing_refine_steps=3)
    off = replace(base.settings, landing_refine_steps=0)
    models = {}
    for name, settings in (("on", on), ("off", off)):
        models[name] = (GPDMGraph(graph.spec, graph.gpdms, graph.segments, graph.candidates,
                                  settings) if method == "graph" else
                        SwitchingGPDM(graph.spec, graph.gpdms, graph.segments,
                                      graph.segment_space, settings))
    g, space, z, s_on, z_on = _jumps(models["on"], 5)
    _, _, _, s_off, z_off = _jumps(models["off"], 5)
    # Refinement draws no random numbers: the same particles jump to the same spaces.
    assert np.array_equal(s_on, s_off)
    moved = np.flatnonzero(s_on != space)
    assert len(moved) > 20
    m = models["on"]
    # Refined: the jumps whose target matches better than refine_max_cost (every candidate
    # exit of the graph; the switching GPDM's uniformly drawn spaces often match worse).
    refined = moved[np.any(z_on[moved] != z_off[moved], axis=1)]
    assert len(refined) > 10
    if method == "graph":
        assert len(refined) == len(moved)

    def next_poses(spaces, zs):
        return m.decode(spaces[refined], m.intra_mean(spaces[refined], zs[refined]))

    own = next_poses(space, z)
    err_on = paired_distance(m.spec, next_poses(s_on, z_on), own)
    err_off = paired_distance(m.spec, next_poses(s_off, z_off), own)
    assert np.mean(err_on) < 0.8 * np.mean(err_off)
    # The truth's next pose gets nearer too (the particle's prediction is near the truth here).
    nxt = m.continuation.timeline.next[g[refined]]
    ok = nxt >= 0
    truth = m.training_poses()[nxt[ok]]
    assert (np.mean(paired_distance(m.spec, next_poses(s_on, z_on)[ok], truth))
            < np.mean(paired_distance(m.spec, next_poses(s_off, z_off)[ok], truth)))


def test_links_are_not_refined(graph):
    """A particle at its segment's last frame goes on through the link exactly as without
    refinement (its own space predicts nothing useful past its end)."""
    a, b = graph.links[0]
    z = np.repeat(graph.gpdms[a].Z_[-1:], 5, axis=0)
    space = np.full(5, a)
    out = {}
    for steps in (0, 3):
        m = GPDMGraph(graph.spec, graph.gpdms, graph.segments, graph.candidates,
                      replace(graph.settings, landing_refine_steps=steps))
        out[steps] = m.inter_transition(space, z, m.decode(space, z), np.random.default_rng(0))
    assert np.all(out[3][0] == b)
    assert np.array_equal(out[0][1], out[3][1])
