"""The viser scene on a small real run: frame changes move the bodies and particles, layers
toggle, the live filter steps stage by stage, cylinders and overlays come out right."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import viser
from test_api import RUN_ID, make_small_run

from app.geometry import Islands, cone_polygons, cones_mesh, weight_colors
from app.runs import Registry
from app.scene import SceneView, model_layout
from app.stepper import LiveStepper
from gpdmgraph.vision.body import BodyModel


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    data = tmp_path_factory.mktemp("data")
    make_small_run(data)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    view = SceneView(server, Registry(data))
    view.set_run(RUN_ID)
    yield view
    server.stop()


def test_cones_mesh_matches_the_body_model() -> None:
    markers = np.random.default_rng(0).normal(0, 300, (15, 3)) + (0, 900, 0)
    body = BodyModel.from_markers(markers)
    vertices, faces = cones_mesh(body, markers, sections=24, scale=1.0)
    reference = body.meshes(markers, sections=24)
    assert vertices.shape == (10 * 50, 3) and faces.shape == (10 * 96, 3)
    np.testing.assert_allclose(vertices[:50], reference[0].vertices, atol=1e-3)
    np.testing.assert_array_equal(faces[96:192].astype(int) - 50, reference[1].faces)


def test_cone_outlines_project_around_the_axis(scene: SceneView) -> None:
    markers = scene.run.truth[0]
    quads = cone_polygons(scene.body, scene.camera, markers)
    axis = scene.camera.project(np.stack([markers[0], markers[1]]))
    np.testing.assert_allclose(0.5 * (quads[0, 0] + quads[0, 3]), axis[0], atol=1e-6)
    width = np.linalg.norm(quads[0, 0] - quads[0, 3])
    depth = scene.camera.to_camera(markers[0])[2]
    assert width == pytest.approx(2 * scene.body.radii[0, 0] * scene.camera.focal / depth)


def test_islands_and_weight_colours() -> None:
    islands = Islands.fit([np.array([[0, 0, 0], [2, 1, 0.0]]), np.array([[5, 5, 5], [6, 5, 5.0]])])
    pts = islands.to_scene(np.array([0, 0, 1]), np.array([[0, 0, 0], [2, 1, 0], [6, 5, 5.0]]))
    assert np.ptp(pts[:2, 0]) == pytest.approx(0.8)
    assert pts[2, 0] - pts[0, 0] > 0.8
    colors = weight_colors(np.array([0.0, 0.5, 1.0]))
    assert colors[0].tolist() == [40, 30, 110] and colors[2].tolist() == [250, 220, 40]


def test_layout_comes_from_the_model(scene: SceneView) -> None:
    layout = model_layout(scene.run)
    assert layout.from_model and len(layout.trajectories) == scene.run.n_spaces
    assert all(t.shape[1] == 3 for t in layout.trajectories)


def test_frame_change_moves_bodies_particles_and_overlay(scene: SceneView) -> None:
    h = scene._handles
    scene.show_frame(0)
    body0, parts0 = h["tracked"].vertices.copy(), h["particles"].points.copy()
    overlay0 = scene.overlay_image.copy()
    scene.show_frame(20)
    assert scene.frame == 20
    assert np.abs(h["tracked"].vertices - body0).max() > 0.05
    assert not np.array_equal(h["particles"].points, parts0)
    assert np.abs(scene.overlay_image.astype(int) - overlay0).mean() > 0.5
    scene.show_frame(999)
    assert scene.frame == scene.run.n_frames - 1


def test_layers_toggle(scene: SceneView) -> None:
    scene.set_layer("truth", False)
    assert scene._handles["truth"].visible is False
    scene.set_layer("truth", True)
    assert scene._handles["truth"].visible is True
    with pytest.raises(KeyError):
        scene.set_layer("nope", True)


def test_live_filter_steps_one_stage_at_a_time(scene: SceneView) -> None:
    stepper = LiveStepper(scene)
    first = stepper.start(scene.run)
    assert first["stage"] == "init"
    before = scene._handles["particles"].colors.copy()
    stages = [stepper.next_stage()["stage"] for _ in range(5)]
    assert stages == ["likelihood", "resampling", "inter_transition", "intra_transition",
                      "mapping"]
    assert stepper.next_stage() == {"frame": 1, "stage": "likelihood",
                                    "ms": pytest.approx(stepper.last["ms"])}
    assert not np.array_equal(scene._handles["particles"].colors, before)
    stepper.close()


def test_unreadable_model_falls_back_to_the_run(scene: SceneView, tmp_path: Path) -> None:
    run = scene.run
    saved = run.model_path
    run.model_path = tmp_path / "missing.gpdmgraph.npz"
    try:
        layout = model_layout(run)
    finally:
        run.model_path = saved
    assert not layout.from_model and len(layout.trajectories) == run.n_spaces
