"""Pose vectors: decode(encode(motion)) gives back every joint within 1 mm over whole sequences."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gpdmgraph import datasets
from gpdmgraph.motion.features import ROOT_TERMS, FeatureSpec


@pytest.mark.parametrize("name", ["07_01", "07_05", "135_06", "jog_017", "131_01"])
def test_round_trip_reproduces_joint_positions(name):
    motion = datasets.load(name, fps=60)
    spec = FeatureSpec.fit([motion])
    X = spec.encode(motion)
    assert 50 <= spec.dim <= 90 and X.shape == (motion.n_frames, spec.dim)
    decoded = spec.decode(X, spec.root_start(motion))
    error = np.linalg.norm(decoded.joint_positions() - motion.joint_positions(), axis=-1)
    assert error.max() < 1.0


def test_joint_positions_vectorised_match_decode(walk60):
    spec = FeatureSpec.fit([walk60])
    X = spec.encode(walk60)
    ground, heading = spec.integrate_root(X, spec.root_start(walk60))
    batch = spec.joint_positions(X, ground, heading)
    assert np.allclose(batch, walk60.joint_positions(), atol=1e-6)
    assert spec.markers(X, ground, heading).shape == (walk60.n_frames, 15, 3)


def test_root_terms_have_physical_values(walk60):
    spec = FeatureSpec.fit([walk60])
    X = spec.encode(walk60)
    root = dict(zip(ROOT_TERMS, X[:, -6:].T, strict=True))
    assert 900 < root["root_height"].mean() < 1000
    # walking forward at about 1.3 m/s, little sideways drift
    assert 1100 < root["root_forward_velocity"].mean() < 1500
    assert abs(root["root_sideways_velocity"].mean()) < 200
    assert np.abs(root["root_pitch"]).max() < 0.5


def test_constant_channels_are_dropped_and_refilled(walk60):
    spec = FeatureSpec.fit([walk60])
    labels = spec.labels
    assert len(labels) == spec.dim
    assert "ltibia.rx" in labels
    assert "rclavicle.rx" not in labels  # constant ~1e-15 in CMU 07
    assert not any(label.startswith("lhipjoint") for label in labels)


def test_feature_spec_save_round_trip(walk60):
    spec = FeatureSpec.fit([walk60])
    again = FeatureSpec.from_arrays(spec.to_arrays())
    X = spec.encode(walk60)
    assert np.array_equal(again.encode(walk60), X)
    assert again.skeleton.names == spec.skeleton.names


def test_exp_maps_are_continuous_in_time(walk60):
    spec = FeatureSpec.fit([walk60])
    joint_part = spec.encode(walk60)[:, : spec.dim - 6]
    assert np.abs(np.diff(joint_part, axis=0)).max() < 0.5


def test_exp_map_stays_continuous_past_half_a_turn(walk60):
    """A joint turning from 0 to 1.5 pi about one axis keeps a continuous rotation vector."""
    angles = np.linspace(0.0, 1.5 * np.pi, 60)
    axis = np.array([0.0, 0.6, 0.8])
    quats = np.concatenate([np.cos(angles / 2)[:, None],
                            np.sin(angles / 2)[:, None] * axis], axis=1)
    rotations = walk60.rotations[:60].copy()
    joint = walk60.skeleton.index("lfemur")
    rotations[:, joint] = -quats  # start in the w < 0 hemisphere on purpose
    motion = replace(walk60.select(1, 60), rotations=rotations)
    spec = FeatureSpec.fit([motion])
    X = spec.encode(motion)
    cols = [i for i, label in enumerate(spec.labels) if label.startswith("lfemur.")]
    rotvec = X[:, cols]
    assert np.abs(np.diff(rotvec, axis=0)).max() < 0.1
    assert np.linalg.norm(rotvec[-1]) == pytest.approx(1.5 * np.pi, abs=1e-6)


def test_markers_fast_path_matches_full_forward_kinematics(walk60, rng):
    from gpdmgraph.motion import marker_indices

    spec = FeatureSpec.fit([walk60])
    X = spec.encode(walk60)[rng.integers(0, walk60.n_frames, 50)]
    X = X + rng.normal(0, 0.1, X.shape)
    ground = rng.normal(0, 500, (50, 2))
    heading = rng.uniform(-np.pi, np.pi, 50)
    full = spec.joint_positions(X, ground, heading)[:, marker_indices(spec.skeleton)]
    assert np.allclose(spec.markers(X, ground, heading), full, atol=1e-9)


def test_compiled_positions_of_any_joints_match_full_forward_kinematics(walk60, rng):
    # the kernel's walk (only the ancestors of the wanted joints) against the numpy forward
    # kinematics of every joint, with rotations near zero (the series branch) and large ones
    from gpdmgraph.motion import landmark_indices

    spec = FeatureSpec.fit([walk60])
    X = spec.encode(walk60)[rng.integers(0, walk60.n_frames, 300)]
    X[:100] += rng.normal(0, 0.5, (100, X.shape[1]))
    X[100:110, :-6] = 1e-9 * rng.normal(size=(10, X.shape[1] - 6))
    ground, heading = rng.normal(0, 500, (300, 2)), rng.uniform(-np.pi, np.pi, 300)
    joints = landmark_indices(spec.skeleton)[::-1]
    full = spec.joint_positions(X, ground, heading)
    np.testing.assert_allclose(spec.selected_positions(X, ground, heading, joints),
                               full[:, joints], rtol=0, atol=1e-9)
    one = spec.selected_positions(X[3], ground[3], heading[3], joints)   # one pose, unbatched
    np.testing.assert_allclose(one[0], full[3, joints], rtol=0, atol=1e-9)
