"""Body model: 10 truncated cones between markers, scaled to the skeleton; trimesh frusta."""

from __future__ import annotations

import numpy as np
import pytest
from vision_fixtures import walk_body, walk_landmarks

from gpdmgraph.vision.body import CONE_NAMES, RADIUS_FRACTIONS, BodyModel, segment_lengths


def test_cones_join_the_markers():
    markers = walk_landmarks()[30, :15]
    body = walk_body()
    starts, ends, u, v, semi0, semi1 = body.sections(markers)
    assert starts.shape == ends.shape == u.shape == v.shape == (10, 3)
    np.testing.assert_array_equal(starts[0], markers[0])   # torso from the pelvis
    np.testing.assert_array_equal(ends[0], markers[1])     # to the thorax
    # the calves end at the soles, sole_mm straight below the ankles (but not below the
    # floor), so they cover the feet
    soles = markers[[11, 14]] - (0.0, body.sole_mm, 0.0)
    soles[:, 1] = np.maximum(soles[:, 1], 0.0)
    np.testing.assert_allclose(ends[[7, 9]], soles)
    np.testing.assert_array_equal(starts[9], markers[13])  # from the knee
    assert np.all(body.scaled(sole_mm=0.0).sections(markers)[1][9] == markers[14])
    # u and v are unit vectors across each cone's axis
    w = (ends - starts) / np.linalg.norm(ends - starts, axis=1, keepdims=True)
    for a, b in ((u, w), (v, w), (u, v)):
        np.testing.assert_allclose((a * b).sum(axis=1), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(np.r_[u, v], axis=1), 1.0)
    # limbs are round; the torso is wider (along u, from shoulder to shoulder) than deep
    np.testing.assert_array_equal(semi0[1:, 0], semi0[1:, 1])
    assert semi0[0, 0] > 1.4 * semi0[0, 1] and semi1[0, 0] > 1.8 * semi1[0, 1]
    shoulders = markers[6] - markers[3]
    assert abs(u[0] @ shoulders) / np.linalg.norm(shoulders) > 0.95


def test_torso_outline_is_its_width_from_the_front_and_its_depth_from_the_side():
    body = walk_body()
    (width0, width1), (depth0, depth1) = body.radii[0], body.torso_depth
    # a torso 4 m in front of the camera (camera coordinates: x right, y down, z ahead)
    upright = np.zeros((15, 3))
    upright[[1, 3, 6]] = (0.0, -450.0, 0.0)
    upright[[3, 9]] += (-180.0, 0.0, 0.0)
    upright[[6, 12]] += (180.0, 0.0, 0.0)
    turn = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # 90 deg about y
    facing, side = upright + (0.0, 0.0, 4000.0), upright @ turn.T + (0.0, 0.0, 4000.0)
    half = body.torso_half_widths(np.stack([facing, side]))
    np.testing.assert_allclose(half[0], [width0, width1], rtol=1e-9)
    np.testing.assert_allclose(half[1], [depth0, depth1], rtol=1e-9)
    halfway = upright @ ((turn + np.eye(3)) / np.sqrt(2.0)).T + (0.0, 0.0, 4000.0)
    np.testing.assert_allclose(body.torso_half_widths(halfway)[0],
                               np.sqrt(0.5 * (width0 ** 2 + depth0 ** 2)), rtol=1e-3)


def test_radii_scale_with_the_skeleton():
    markers = walk_landmarks()[:, :15]
    body = walk_body()
    bigger = BodyModel.from_markers(markers * 1.25)
    np.testing.assert_allclose(bigger.radii, 1.25 * body.radii)
    lengths = np.median(segment_lengths(markers), axis=0)
    assert body.radii[0, 0] == pytest.approx(RADIUS_FRACTIONS[0, 0] * lengths[0])
    # left and right limbs are the same size; a torso is wider than a forearm
    np.testing.assert_array_equal(body.radii[[2, 3, 6, 7]], body.radii[[4, 5, 8, 9]])
    assert 150 < body.radii[0, 1] < 250 and 20 < body.radii[3, 1] < 45
    assert 80 < body.torso_depth[0] < 130


def test_meshes_are_closed_frusta_of_the_right_volume():
    markers = walk_landmarks()[30, :15]
    body = walk_body()
    meshes = body.meshes(markers, sections=64)
    assert len(meshes) == len(CONE_NAMES)
    starts, ends, _, _, semi0, semi1 = body.sections(markers)
    lengths = np.linalg.norm(ends - starts, axis=1)
    for mesh, length, (a0, b0), (a1, b1) in zip(meshes, lengths, semi0, semi1, strict=True):
        assert mesh.is_watertight
        # the area of the section, pi a(t) b(t), integrated along the axis
        exact = np.pi * length * (a0 * b0 + 0.5 * (a0 * (b1 - b0) + b0 * (a1 - a0))
                                  + (a1 - a0) * (b1 - b0) / 3.0)
        assert mesh.volume == pytest.approx(exact, rel=0.01)
    np.testing.assert_allclose(meshes[0].bounds.mean(axis=0)[1],
                               0.5 * (markers[0, 1] + markers[1, 1]), atol=40.0)


def test_bad_radii_are_refused():
    with pytest.raises(ValueError, match="radii"):
        BodyModel(np.ones((9, 2)))
