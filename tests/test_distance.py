"""Eq. 8 pose distance: zero on equal poses, symmetric, sign-flip invariant, equals a loop."""

from __future__ import annotations

import numpy as np

from gpdmgraph.motion.distance import joint_weights, paired_distance, pose_distance, quat_distance
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.motion.rotations import quat_conjugate, quat_multiply, quat_to_rotvec


def _spec_and_poses(walk60, rng, n=40):
    spec = FeatureSpec.fit([walk60])
    X = spec.encode(walk60)
    noisy = X[rng.integers(0, len(X), n)] + rng.normal(0, 0.2, (n, spec.dim))
    return spec, noisy


def test_zero_symmetric_and_matches_a_loop(walk60, rng):
    spec, X = _spec_and_poses(walk60, rng)
    D = pose_distance(spec, X, X[:25])
    assert D.shape == (40, 25)
    assert np.allclose(np.diag(D[:25, :25]), 0.0, atol=1e-12)
    assert np.allclose(D[:25], D[:25].T, atol=1e-12)
    weights = joint_weights(spec)
    q = spec.joint_quaternions(X)
    loop = np.zeros((40, 25))
    for a in range(40):
        for b in range(25):
            for j in range(q.shape[1]):
                rel = quat_multiply(quat_conjugate(q[a, j]), q[b, j])
                half_angle = np.linalg.norm(quat_to_rotvec(rel)) / 2
                loop[a, b] += weights[j] * half_angle**2
    assert np.allclose(D, loop, atol=1e-9)
    full = pose_distance(spec, X[:25], X[5:30])
    assert np.allclose(paired_distance(spec, X[:25], X[5:30]), np.diag(full), atol=1e-12)


def test_unchanged_when_a_quaternion_flips_sign(walk60, rng):
    spec, X = _spec_and_poses(walk60, rng, n=10)
    q = spec.joint_quaternions(X)
    flipped = q.copy()
    flipped[:, 3] *= -1
    flipped[::2, 0] *= -1
    w = joint_weights(spec)
    assert np.allclose(quat_distance(q, q, w), quat_distance(flipped, q, w), atol=1e-12)


def test_weights_are_larger_near_the_root(walk60):
    spec = FeatureSpec.fit([walk60])
    w = joint_weights(spec)
    names = [spec.skeleton.names[j] for j in spec.moving_joints]
    by_name = dict(zip(names, w[1:], strict=True))
    assert by_name["lfemur"] > by_name["ltibia"] > by_name["lfoot"]
    assert w[0] == 1.0


def test_distance_grows_with_phase_difference(walk60):
    spec = FeatureSpec.fit([walk60])
    X = spec.encode(walk60)
    d = pose_distance(spec, X[:1], X[:30])[0]
    assert abs(d[0]) < 1e-12 and d[1] < d[5] < d[15]
