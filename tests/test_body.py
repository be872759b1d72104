"""Body model: 10 truncated cones between markers, scaled to the skeleton; trimesh frusta."""

from __future__ import annotations

import numpy as np
import pytest
from vision_fixtures import walk_body, walk_landmarks

from gpdmgraph.vision.body import CONE_NAMES, RADIUS_FRACTIONS, BodyModel, segment_lengths


def test_cones_join_the_markers():
    markers = walk_landmarks()[:7, :15]
    starts, ends, r0, r1 = walk_body().cones(markers)
    assert starts.shape == ends.shape == (7, 10, 3) and r0.shape == r1.shape == (10,)
    np.testing.assert_array_equal(starts[:, 0], markers[:, 0])   # torso from the pelvis
    np.testing.assert_array_equal(ends[:, 0], markers[:, 1])     # to the thorax
    # the calves end at the soles, sole_mm straight below the ankles, so they cover the feet
    body = walk_body()
    soles = markers[:, [11, 14]] - np.array([0.0, body.sole_mm, 0.0])
    np.testing.assert_allclose(ends[:, [7, 9]], soles)
    np.testing.assert_array_equal(starts[:, 9], markers[:, 13])  # from the knee
    assert np.all(body.scaled(sole_mm=0.0).cones(markers)[1][:, 9] == markers[:, 14])


def test_radii_scale_with_the_skeleton():
    markers = walk_landmarks()[:, :15]
    body = walk_body()
    bigger = BodyModel.from_markers(markers * 1.25)
    np.testing.assert_allclose(bigger.radii, 1.25 * body.radii)
    lengths = np.median(segment_lengths(markers), axis=0)
    assert body.radii[0, 0] == pytest.approx(RADIUS_FRACTIONS[0, 0] * lengths[0])
    # left and right limbs are the same size; a torso is wider than a forearm
    np.testing.assert_array_equal(body.radii[[2, 3, 6, 7]], body.radii[[4, 5, 8, 9]])
    assert 90 < body.radii[0, 1] < 160 and 20 < body.radii[3, 1] < 45


def test_meshes_are_closed_frusta_of_the_right_volume():
    markers = walk_landmarks()[30, :15]
    body = walk_body()
    meshes = body.meshes(markers, sections=64)
    assert len(meshes) == len(CONE_NAMES)
    lengths = segment_lengths(body.cone_points(markers))
    for mesh, length, (r0, r1) in zip(meshes, lengths, body.radii, strict=True):
        assert mesh.is_watertight
        exact = np.pi * length / 3.0 * (r0 * r0 + r0 * r1 + r1 * r1)
        assert mesh.volume == pytest.approx(exact, rel=0.01)
    np.testing.assert_allclose(meshes[0].bounds.mean(axis=0)[1],
                               0.5 * (markers[0, 1] + markers[1, 1]), atol=40.0)


def test_bad_radii_are_refused():
    with pytest.raises(ValueError, match="radii"):
        BodyModel(np.ones((9, 2)))
