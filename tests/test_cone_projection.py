"""The compiled cone projection against the numpy version, to the bit (seeded)."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
from vision_fixtures import walk_body, walk_camera, walk_landmarks

from gpdmgraph.vision.likelihood import project_cones, project_cones_numpy


def _assert_same(a, b):
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert x.dtype == y.dtype == np.float32 and x.shape == y.shape, f.name
        assert np.array_equal(x.view(np.int32), y.view(np.int32)), f.name


def test_compiled_projection_is_numpys_to_the_bit():
    rng = np.random.default_rng(4)
    markers = walk_landmarks()[:, :15]
    camera, body = walk_camera(), walk_body()
    for spread in (0.0, 30.0, 300.0):
        poses = markers[rng.integers(0, len(markers), 400)] + rng.normal(0, spread, (400, 15, 3))
        poses[0] = poses[0, :1]   # every marker at one point: zero-length cones
        poses[1, :, 2] = -camera.t[2] - 1.0   # near or behind the camera: clamped depths
        _assert_same(project_cones(poses, camera, body), project_cones_numpy(poses, camera, body))


def test_distortion_takes_the_numpy_version():
    camera = replace(walk_camera(), dist=np.array([0.01, 0.0, 0.0, 0.0, 0.0]))
    markers = walk_landmarks()[:20, :15]
    cones = project_cones(markers, camera, walk_body())
    _assert_same(cones, project_cones_numpy(markers, camera, walk_body()))
    plain = project_cones(markers, walk_camera(), walk_body())
    assert not np.array_equal(cones.start, plain.start)


def test_camera_points_are_to_cameras():
    """Bit for bit ``Camera.to_camera`` (by the kernel where EXACT_TRANSFORM, else numpy)."""
    from gpdmgraph.vision import cone_projection

    camera = walk_camera()
    rng = np.random.default_rng(8)
    points = (walk_landmarks()[rng.integers(0, 150, 300), :15]
              + rng.normal(0.0, 100.0, (300, 15, 3))).astype(np.float32)
    points[0] = 0.0
    want = camera.to_camera(points)
    got = cone_projection.camera_points(points, camera.R, camera.t)
    assert got.dtype == np.float32 and np.array_equal(got.view(np.int32), want.view(np.int32))
    out = np.empty_like(points)
    cone_projection._camera_points_kernel(points, camera.R.T.astype(np.float32).copy(),
                                          camera.t.astype(np.float32), out)
    assert np.allclose(out, want, rtol=1e-6, atol=1e-3)   # anywhere: the same transform
    if cone_projection.EXACT_TRANSFORM:   # then the kernel itself is numpy's, to the bit
        assert np.array_equal(out.view(np.int32), want.view(np.int32))


def test_torso_half_widths_are_the_bodys():
    from gpdmgraph.vision import cone_projection

    camera, body = walk_camera(), walk_body()
    rng = np.random.default_rng(9)
    points = (walk_landmarks()[rng.integers(0, 150, 300), :15]
              + rng.normal(0.0, 40.0, (300, 15, 3))).astype(np.float32)
    points[0] = points[0, :1]   # a degenerate torso: every point at one place
    cam = camera.to_camera(points)
    want = body.torso_half_widths(cam)
    got = cone_projection.torso_half_widths(body, cam)
    assert got.dtype == np.float32 and np.array_equal(got.view(np.int32), want.view(np.int32))
    out = np.empty((300, 2), np.float32)
    cone_projection.torso_half_widths_kernel(cam, body.radii[0].astype(np.float32),
                                             body.torso_depth.astype(np.float32), out)
    assert np.allclose(out, want, rtol=1e-5)
    if cone_projection.EXACT_TORSO:
        assert np.array_equal(out.view(np.int32), want.view(np.int32))
