"""The compiled edge cost keeps its bits through restructurings (seeded poses on a walk frame).

The words below are what the kernel gave before its edge points were placed and tested in
branch-free loops (2026-12-21): the same comparisons and the same sum order give the same
float32 values, which tracking runs depend on to the bit (test_likelihood.py compares the
costs with the numpy reference, to 2e-6)."""

from __future__ import annotations

import numpy as np
from vision_fixtures import walk_body, walk_bundle

from gpdmgraph.vision.bundle import CaptureBundle
from gpdmgraph.vision.likelihood import likelihood_terms

EDGE_WORDS = [0x3F095D5B, 0x3F0C81FA, 0x3F1D5A8A, 0x3F1CF03F, 0x3F1D46A6, 0x3F1C8CD8,
              0x3F16852C, 0x3F078DDC, 0x3F1564C7, 0x3F11E1FE, 0x3F02C9F2, 0x3F0B5AA9]


def test_edge_cost_bits_of_seeded_poses():
    bundle = CaptureBundle.open(walk_bundle())
    rng = np.random.default_rng(12)
    poses = bundle.truth.markers[40][None] + rng.normal(0, 40, (12, 15, 3))
    edge = likelihood_terms(poses, bundle.observation(40), bundle.camera, walk_body())["edge"]
    assert edge.view(np.uint32).tolist() == EDGE_WORDS
