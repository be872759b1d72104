"""The scene's pure parts without viser: layout (views, links, trail), picking and colours."""

from __future__ import annotations

import numpy as np
import pytest

from app.colors import (
    TRACKED_RGB,
    TRAIL_LIGHT_RGB,
    scale_colors,
    swatch_legend,
    trail_colors,
    weight_colors,
    weight_scale_legend,
)
from app.geometry import Islands, fit_to_aspect
from app.layout import (
    camera_views,
    frame_axes,
    ground_extent,
    link_segments,
    shifted_view,
    trail_segments,
)
from app.panels.link import LinkState, link_url, parse_link
from app.picking import nearest_to_ray, pick_in_island, side_offset_mm
from gpdmgraph.vision.camera import Camera


def _islands(k: int = 3) -> Islands:
    rng = np.random.default_rng(0)
    return Islands.fit([rng.normal(size=(20, 3)) for _ in range(k)], anchor=(0.0, 2.0, -1.0))


def _camera() -> Camera:
    # 4 m back along +z, looking at the origin (-z), 640 x 480
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    R = np.diag([1.0, -1.0, -1.0])      # camera x right, y down, z forward = world -z
    t = -R @ np.array([0.0, 1000.0, 4000.0])
    return Camera(K=K, R=R, t=t, width=640, height=480, fps=60.0)


def test_links_arch_between_island_tops_on_opposite_sides() -> None:
    islands = _islands()
    seg = link_segments(islands, [(0, 2), (2, 0)])
    assert seg.shape == (4, 2, 3)
    top = np.array([0.0, 0.45, 0.0])
    np.testing.assert_allclose(seg[0, 0], islands.origins[0] + top, atol=1e-6)
    np.testing.assert_allclose(seg[2, 1], islands.origins[2] + top, atol=1e-6)
    # the arch's middle is above both ends, and a -> b and b -> a bend to opposite sides
    mid_ab, mid_ba = seg[0, 1], seg[1, 1]
    assert mid_ab[1] > seg[0, 0][1] + 0.15 and mid_ba[1] > seg[1, 0][1] + 0.15
    row = islands.origins[-1] - islands.origins[0]
    depth = np.cross(row, (0.0, 1.0, 0.0))
    assert np.dot(mid_ab - mid_ba, depth) > 0.2 * np.linalg.norm(depth)
    assert link_segments(islands, []).shape == (2, 2, 3)   # a placeholder, drawn hidden


def test_trail_breaks_at_a_jump_and_keeps_the_last_frames() -> None:
    points = np.arange(30 * 3, dtype=np.float32).reshape(30, 3)
    spaces = np.zeros(30, np.intp)
    spaces[15:] = 1
    seg = trail_segments(points, spaces, 20, frames=10)
    # frames 10..20: ten steps, the 14 -> 15 jump is not drawn
    assert seg.shape == (9, 2, 3)
    np.testing.assert_array_equal(seg[-1], points[19:21])
    assert not any(np.array_equal(s, points[14:16]) for s in seg)
    assert trail_segments(points, spaces, 0).shape == (0, 2, 3)


def test_views_frame_the_body_the_islands_and_the_camera() -> None:
    camera = _camera()
    mid = np.array([0.2, -0.3])
    body, forward, right = frame_axes(mid, camera)
    np.testing.assert_allclose(body, (0.2, 0.9, -0.3))
    assert forward[1] == 0.0 and forward[2] < -0.9         # away from the camera
    np.testing.assert_allclose(np.dot(forward, right), 0.0, atol=1e-12)
    islands = _islands()
    views = camera_views(islands, body, forward, camera)
    assert set(views) == {"body", "latent", "camera"}
    np.testing.assert_allclose(views["camera"].position, camera.center * 1e-3)
    sight = np.subtract(views["camera"].look_at, views["camera"].position)
    np.testing.assert_allclose(sight / np.linalg.norm(sight), camera.R[2])
    assert "camera" not in camera_views(islands, *frame_axes(mid, None)[:2], None)
    for view in (views["body"], views["latent"]):
        assert np.linalg.norm(np.subtract(view.look_at, view.position)) > 1.0


def test_shifted_view_keeps_the_direction_and_moves_the_target_left() -> None:
    eye, target = np.array([0.0, 1.0, 5.0]), np.array([0.0, 1.0, 0.0])
    view = shifted_view(eye, target, fraction=0.2)
    np.testing.assert_allclose(np.subtract(view.look_at, view.position), target - eye)
    # the camera slides to its right (+x looking down -z): the target appears left of centre
    assert view.position[0] == pytest.approx(1.0) and view.look_at[0] == pytest.approx(1.0)


def test_ground_grid_holds_the_walk() -> None:
    markers = np.zeros((5, 15, 3))
    markers[:, 0, 0] = np.linspace(-3000, 9000, 5)
    mid, extent = ground_extent(markers)
    np.testing.assert_allclose(mid, (3.0, 0.0))
    assert extent == pytest.approx(18.0)
    assert ground_extent(np.zeros((2, 15, 3)))[1] == 8.0


def test_pick_finds_the_training_point_or_the_particle_the_ray_passes() -> None:
    islands = _islands()
    rng = np.random.default_rng(1)
    trajectory = rng.normal(size=(20, 3))
    particles_space = np.array([0, 1, 1, 2, 1])
    particles_z = rng.normal(size=(5, 3))
    target = islands.to_scene(np.array([1]), particles_z[2:3])[0]
    origin = target + np.array([0.0, 0.0, 3.0])
    kind, index, z = pick_in_island(islands, 1, trajectory, particles_space, particles_z,
                                    origin, target - origin)
    assert (kind, index) == ("particle", 2)
    np.testing.assert_array_equal(z, particles_z[2])
    target = islands.to_scene(np.array([1]), trajectory[7:8])[0]
    kind, index, _ = pick_in_island(islands, 1, trajectory, particles_space[:1],
                                    particles_z[:1], target + (0, 3.0, 0), (0, -1.0, 0))
    assert (kind, index) == ("training frame", 7)
    # a point behind the ray's origin is never picked
    assert nearest_to_ray(np.array([[0, 0, -0.01], [0, 1.0, 5.0]]), np.zeros(3),
                          np.array([0, 0, 1.0])) == 1


def test_picked_pose_stands_a_metre_to_the_cameras_right() -> None:
    offset = side_offset_mm(_camera())
    np.testing.assert_allclose(offset, (1000.0, 0.0))
    np.testing.assert_allclose(np.linalg.norm(side_offset_mm(None)), 1000.0)


def test_colour_scales() -> None:
    # uniform weights sit in the middle of the scale, not at its top
    uniform = weight_colors(np.full(4, 0.25))
    assert len({tuple(c) for c in uniform}) == 1
    assert uniform[0].tolist() == scale_colors(np.array([0.5]))[0].tolist()
    assert weight_colors(np.zeros(3)).tolist() == [[40, 30, 110]] * 3
    # with ESS about 80 of 1000 the heavy and the light particles get different colours
    w = np.full(1000, 1e-6)
    w[:80] = (1 - w[80:].sum()) / 80
    colors = weight_colors(w).astype(int)
    assert np.abs(colors[0] - colors[500]).sum() > 150
    assert "linear-gradient" in weight_scale_legend() and "0 = 1/P" in weight_scale_legend()
    legend = swatch_legend([("tracked", TRACKED_RGB, "outline"), ("truth", (1, 2, 3), "fill")])
    assert "#e6781e" in legend and "#010203" in legend and "tracked" in legend
    trail = trail_colors(4)
    assert trail.shape == (4, 2, 3) and trail.dtype == np.uint8
    np.testing.assert_array_equal(trail[-1, 0], TRACKED_RGB)
    assert np.abs(trail[0, 0].astype(int) - TRAIL_LIGHT_RGB).max() < \
        np.abs(trail[0, 0].astype(int) - TRACKED_RGB).max()


def test_video_padded_to_the_window_shape_is_not_stretched() -> None:
    image = np.full((48, 64, 3), 200, np.uint8)
    wide = fit_to_aspect(image, 2.0)
    assert wide.shape == (48, 96, 3)
    np.testing.assert_array_equal(wide[:, 16:80], image)
    assert (wide[:, :16] == 24).all()
    tall = fit_to_aspect(image, 1.0)
    assert tall.shape == (64, 64, 3) and (tall[:8] == 24).all()
    assert fit_to_aspect(image, 64 / 48).shape == image.shape


def test_links_parse_and_write_the_state() -> None:
    runs = ["runs--a", "runs--b", "runs--c"]
    views = ("body", "latent", "camera")
    state = parse_link("http://h:1/?run=runs--b&frame=12&view=latent&tab=Coach"
                       "&compare=runs--a,runs--b,nope", runs, views)
    assert state == LinkState("runs--b", 12, "latent", ("runs--a",))
    # hostile or stale links fall back to the defaults instead of failing
    assert parse_link("?run=../../etc&frame=-3&view=x&compare=", runs, views) == LinkState()
    assert parse_link("?frame=1e9x", runs, views).frame is None
    assert parse_link("", runs, views) == LinkState()
    url = link_url("http://h:1/?old=1", state, tab="Coach")
    assert url == "http://h:1/?run=runs--b&frame=12&view=latent&compare=runs--a&tab=Coach"
    assert parse_link(url, runs, views) == state
    assert link_url("http://h:1/", LinkState()) == "http://h:1/"
