"""The viser scene on a small real run: frame changes move the bodies and particles, layers
toggle, the live filter steps stage by stage, cylinders and overlays come out right."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import viser
from test_api import RUN_ID, make_small_run

from app import pipeline
from app.angles import JOINTS, angles_table, joint_angles
from app.colors import weight_colors
from app.geometry import Islands, cone_polygons, cones_mesh
from app.gui import Gui
from app.layout import TRAIL_FRAMES, best_particles, model_layout
from app.picking import nearest_to_ray
from app.plots import cursor, fixed_scales, nice_top, resampling_rule, weight_histogram
from app.recording import recording_path
from app.runs import Registry
from app.scene import SceneView
from app.stepper import LiveStepper
from app.store import AnnotationStore
from gpdmgraph.track.filter import STAGES
from gpdmgraph.vision.body import BodyModel

OTHER_FILE = "runs/z-switching.run.npz"
OTHER_ID = "runs--z-switching"


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    data = tmp_path_factory.mktemp("data")
    make_small_run(data)
    # a second method on the same capture and model, to compare with
    pipeline.track(data, "bundles/small", "models/small.gpdmgraph.npz", OTHER_FILE, "switching",
                   particles=100, seed=1)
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
    np.testing.assert_allclose(0.5 * (quads[0, 0] + quads[0, 3]), axis[0], atol=1e-3)
    width = np.linalg.norm(quads[0, 0] - quads[0, 3])
    in_camera = scene.camera.to_camera(scene.body.cone_points(markers))
    half = scene.body.torso_half_widths(in_camera)[0]     # the elliptical torso's outline
    assert width == pytest.approx(2 * half * scene.camera.focal / in_camera[0, 2], rel=1e-5)


def test_islands_and_weight_colours() -> None:
    islands = Islands.fit([np.array([[0, 0, 0], [2, 1, 0.0]]), np.array([[5, 5, 5], [6, 5, 5.0]])])
    pts = islands.to_scene(np.array([0, 0, 1]), np.array([[0, 0, 0], [2, 1, 0], [6, 5, 5.0]]))
    assert np.ptp(pts[:2, 0]) == pytest.approx(0.8)
    assert pts[2, 0] - pts[0, 0] > 0.8
    # log10(P w): -inf and -2 are the scale's dark end, +2 (100 x uniform) its yellow end
    w = np.zeros(1000)
    w[:3] = (0.0, 1e-5, 0.1)
    w[3:] = (1.0 - w[:3].sum()) / 997
    colors = weight_colors(w)
    assert colors[0].tolist() == colors[1].tolist() == [40, 30, 110]
    assert colors[2].tolist() == [250, 220, 40]
    assert 0 < np.abs(colors[3].astype(int) - colors[0]).sum()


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
    infos = [stepper.next_stage() for _ in range(5)]
    assert [i["stage"] for i in infos] == list(STAGES)
    # each stage says what it did, from the live particles
    likelihood, resampling, inter, intra, mapping = (i["explain"] for i in infos)
    assert likelihood.numbers["ess"] == pytest.approx(infos[0]["ess"])
    assert resampling.numbers["ess_before"] == pytest.approx(infos[0]["ess"])
    assert resampling.numbers["ess_after"] == pytest.approx(scene.run.n_particles)
    assert 1 <= resampling.numbers["distinct"] < scene.run.n_particles
    assert inter.numbers["jumped"] == sum(n for _, _, n in inter.jumps)
    assert scene._handles["jump_arrows"].visible is False or inter.numbers["jumped"] > 0
    assert intra.numbers["latent_median"] > 0 and intra.numbers["ground_mean_mm"] > 0
    assert mapping.numbers["pose_spread_mm"] > 0
    info = stepper.next_stage()
    assert (info["frame"], info["stage"], info["start"]) == (1, "likelihood",
                                                             "the true first pose")
    assert 1.0 <= info["ess"] <= scene.run.n_particles
    # the particles' speed scales start log-normal around 1 with a spread of about 0.2
    assert 0.8 < first["speed"] < 1.25 and 0.1 < first["speed_spread"] < 0.35
    assert 0.5 < info["speed"] < 2.0 and info["speed_spread"] > 0.0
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


def test_trail_follows_the_best_particle(scene: SceneView) -> None:
    space, z = best_particles(scene.run)
    t = 25
    best = int(np.argmax(scene.run.arrays["particles_weight"][t]))
    assert space[t] == scene.run.arrays["particles_space"][t, best]
    np.testing.assert_array_equal(z[t], scene.run.arrays["particles_z"][t, best])
    segments = scene.trail_segments(t)
    same = int(np.sum(space[t - TRAIL_FRAMES:t] == space[t - TRAIL_FRAMES + 1:t + 1]))
    assert segments.shape == (same, 2, 3)
    end = scene.islands.to_scene(space[t:t + 1], z[t:t + 1])[0]
    if space[t - 1] == space[t]:
        np.testing.assert_allclose(segments[-1, 1], end, atol=1e-6)
    assert scene.trail_segments(0).shape == (0, 2, 3)
    scene.show_frame(t)
    assert scene._handles["trail"].visible == (same > 0)


def test_click_ray_picks_a_training_point_and_decodes_its_pose(scene: SceneView) -> None:
    scene.show_frame(5)
    model = scene.layout.model
    k, i = 1, 7
    z = scene.layout.trajectories[k][i]
    target = scene.islands.to_scene(np.array([k]), z[None])[0]
    origin = target + np.array([0.0, 0.0, 3.0])
    picked = scene.pick_ray(k, origin, target - origin)
    assert (picked.space, picked.kind, picked.index) == (k, "training frame", i)
    np.testing.assert_allclose(picked.pose, model.gpdms[k].pose_mean(z[None])[0])
    a = scene.run.arrays
    at = model.spec.markers(picked.pose[None], a["estimate_ground"][5][None],
                            a["estimate_heading"][5:6])[0]
    offset = picked.markers[:, [0, 2]] - at[:, [0, 2]]
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), 1000.0, rtol=1e-6)
    np.testing.assert_allclose(picked.markers[:, 1], at[:, 1])
    assert scene._handles["picked"].visible is True
    scene.clear_pick()
    assert scene._handles["picked"].visible is False and scene.picked is None


def test_click_ray_picks_a_particle(scene: SceneView) -> None:
    scene.show_frame(3)
    a = scene.run.arrays
    j = int(np.argmax(a["particles_weight"][3]))
    k = int(a["particles_space"][3, j])
    target = scene.islands.to_scene(np.array([k]), a["particles_z"][3, j][None])[0]
    origin = target + np.array([0.3, 0.2, 2.0])
    picked = scene.pick_ray(k, origin, target - origin)
    assert picked.kind == "particle" and picked.index == j
    assert nearest_to_ray(np.array([[0, 0, -1.0], [0, 0.1, 1.0]]), np.zeros(3),
                          np.array([0, 0, 1.0])) == 1
    scene.clear_pick()


def test_joint_angles_of_a_known_pose() -> None:
    m = np.zeros((15, 3))
    names = ("pelvis", "thorax", "head", "lshoulder", "lelbow", "lwrist", "rshoulder",
             "relbow", "rwrist", "lhip", "lknee", "lankle", "rhip", "rknee", "rankle")
    p = dict(zip(names, range(15), strict=True))
    # facing +z, left is +x; left leg: thigh 90 deg forward, shank straight down (knee 90)
    m[p["pelvis"]] = (0, 1000, 0)
    m[p["thorax"]] = (0, 1500, 0)
    m[p["lhip"]], m[p["rhip"]] = (100, 1000, 0), (-100, 1000, 0)
    m[p["lknee"]], m[p["lankle"]] = (100, 1000, 400), (100, 600, 400)
    m[p["rknee"]], m[p["rankle"]] = (-100, 600, -50), (-100, 200, -50)
    m[p["lshoulder"]], m[p["rshoulder"]] = (200, 1500, 0), (-200, 1500, 0)
    m[p["lelbow"]], m[p["lwrist"]] = (200, 1200, 0), (200, 1200, 300)
    m[p["relbow"]], m[p["rwrist"]] = (-200, 1500 - 300 * np.cos(0.5), -300 * np.sin(0.5)), \
        (-200, 1000, -300)
    angles = joint_angles(m[None])[0]
    hip, knee, shoulder, elbow = (JOINTS.index(j) for j in ("hip", "knee", "shoulder", "elbow"))
    assert angles[hip, 0] == pytest.approx(90.0) and angles[knee, 0] == pytest.approx(90.0)
    assert angles[hip, 1] == pytest.approx(-np.degrees(np.arctan2(50, 400)))
    assert angles[knee, 1] == pytest.approx(np.degrees(np.arctan2(50, 400)))
    assert angles[shoulder, 0] == pytest.approx(0.0, abs=1e-9)
    assert angles[elbow, 0] == pytest.approx(90.0)
    assert angles[shoulder, 1] == pytest.approx(-np.degrees(0.5))
    table = angles_table(angles, angles)
    assert "| knee flexion | 90° | 7° | 90° | 7° |" in table


def test_weight_histogram_and_plot_settings() -> None:
    w = np.array([0.5, 0.25, 0.25, 0.0])
    x, y = weight_histogram(w, bins=4)
    assert x.shape == (10,) and y.shape == (10,)
    assert y.sum() == pytest.approx(2 * len(w))
    assert x[0] == -3.0 and x[-1] == pytest.approx(np.log10(4))
    assert y[1] == 1  # the zero weight lands in the first bin
    threshold, rule = resampling_rule({}, 200)
    assert threshold == 200 and "every frame" in rule
    assert "3 annealing layers" in resampling_rule({"annealing_layers": 3}, 200)[1]
    assert "likelihood^" not in rule   # a run from before tempering, or an untempered one
    tempered = resampling_rule({"likelihood_scale": 0.5, "lost_likelihood_scale": 1.0}, 200)[1]
    assert "likelihood^0.5 (tracked), ^1 (lost)" in tempered
    scales = fixed_scales((0, 29), (0, 120))
    assert scales["x"] == {"time": False, "auto": False, "range": [0.0, 29.0]}
    assert scales["y"]["range"] == [0.0, 120.0] and scales["y"]["auto"] is False
    assert nice_top(np.array([np.nan, 93.0, 12.0])) == pytest.approx(98.0)
    assert nice_top(np.array([np.nan])) == 1.0
    c = cursor(np.array([1.0, 2.0, 3.0]), 1)
    assert np.isnan(c[[0, 2]]).all() and c[1] == 2.0
    assert np.isnan(cursor(np.array([1.0]), 5)).all()


def test_gui_drives_one_scene(scene: SceneView, tmp_path: Path) -> None:
    server = scene.target
    gui = Gui(server, scene, scene.registry, AnnotationStore(tmp_path / "a.sqlite"))
    try:
        run = scene.run
        gui.playback.jump.value = 7
        gui.playback.go_to(3)
        assert scene.frame == 3
        gui.playback.transport_step("N ▶")
        assert scene.frame == 10
        gui.playback.transport_step("◀ 1")
        assert scene.frame == 9
        # hotkeys run on viser's thread pool: steps pressed together must all count
        with ThreadPoolExecutor(8) as pool:
            list(pool.map(gui.playback.step, [1] * 12 + [-1] * 4))
        assert scene.frame == int(gui.playback.slider.value) == 17
        gui.playback.go_to(9)
        angles = gui.coach.angles.content
        assert "| knee flexion |" in angles and "truth L" in angles
        x, y = weight_histogram(run.arrays["particles_weight"][9])
        np.testing.assert_array_equal(gui.filter.hist.data[1], y)
        assert np.nanmax(gui.filter.ess_plot.data[4]) == pytest.approx(run.arrays["ess"][9])
        gui.playback.loop_range.value = (5, 8)
        assert [gui.playback.next_play_frame(t) for t in (5, 7, 8, 20)] == [6, 8, 5, 5]
        gui.playback.loop.value = False
        playback = gui.playback
        assert playback.next_play_frame(8) == 9
        assert playback.next_play_frame(run.n_frames - 1) is None
        gui.filter.live_init.value = "training frame"
        gui.filter.live_frame.value = 12
        info = gui.filter.live(None, "start")
        assert info["start"].startswith("training pose (space ")
        assert gui.filter.live(None, "frame")["stage"] == "mapping"
    finally:
        gui.close()


def test_live_filter_from_a_training_pose_without_truth(scene: SceneView) -> None:
    stepper = LiveStepper(scene)
    poses, labels = stepper.training_poses(scene.run)
    model = scene.layout.model
    assert poses.shape == (sum(len(g.Y_) for g in model.gpdms), model.spec.dim)
    assert labels[0] == "space 0, frame 0"
    saved = scene.run.arrays.pop("truth_markers")
    try:
        info = stepper.start(scene.run, training_frame=len(labels) - 1)
        assert info["start"] == f"training pose ({labels[-1]})"
        first = stepper.filter.state.markers.mean(axis=0)
        estimate = scene.run.arrays["estimate_markers"][0]
        assert np.abs(first[0, [0, 2]] - estimate[0, [0, 2]]).max() < 150.0
        assert stepper.finish_frame()["frame"] == 0
        with pytest.raises(Exception, match="outside"):
            stepper.start(scene.run, training_frame=len(labels))
    finally:
        scene.run.arrays["truth_markers"] = saved
        stepper.close()


def test_compare_runs_on_one_cursor(scene: SceneView, tmp_path: Path) -> None:
    gui = Gui(scene.target, scene, scene.registry, AnnotationStore(tmp_path / "a.sqlite"))
    try:
        gui.select_run(RUN_ID)
        assert list(gui.compare.boxes) == [OTHER_ID]
        gui.compare.select([OTHER_ID])
        other = scene.registry.run(OTHER_ID)
        assert [r.id for r in scene.compared] == [OTHER_ID]
        gui.playback.go_to(7)
        nodes = scene._compare_nodes[0]
        np.testing.assert_allclose(nodes["body"].vertices,
                                   cones_mesh(scene.body, other.arrays["estimate_markers"][7])[0])
        assert nodes["particles"].points.shape == (100, 3)
        # its islands stand above this run's
        assert nodes["islands"].origins[:, 1].min() > scene.islands.origins[:, 1].max() + 0.5
        # both curves, the cursor on this run's, the difference, and the numbers
        x, mine, theirs, point = gui.coach.plot.data
        np.testing.assert_allclose(mine, scene.run.error_mm)
        np.testing.assert_allclose(theirs, other.error_mm)
        assert point[7] == pytest.approx(scene.run.error_mm[7])
        diff = gui.coach.diff_plot.data[1]
        np.testing.assert_allclose(diff, other.error_mm - scene.run.error_mm)
        delta = other.error_mm[7] - scene.run.error_mm[7]
        assert f"({delta:+.1f} mm vs this run)" in gui.coach.error_now.content
        assert OTHER_ID in gui.legend.content and OTHER_ID in gui.coach.legend.content
        gui.compare.select([])
        assert scene.compared == [] and gui.coach.diff_plot is None
    finally:
        gui.close()


def test_camera_view_puts_the_video_behind_the_bodies(scene: SceneView) -> None:
    scene.set_view("camera")
    try:
        scene.show_frame(4)
        assert scene._background_on and scene._handles["camera"].visible is False
        assert scene._handles["tracked"].wireframe is True
        scene.set_full_window(True)
        assert scene._handles["particles"].visible is False
        assert scene._handles["ground"].visible is False
    finally:
        scene.set_full_window(False)
    assert scene.view_name == "body" and not scene._background_on
    assert scene._handles["camera"].visible is True and scene._handles["particles"].visible


def test_coach_saves_an_offline_recording(scene: SceneView, tmp_path: Path) -> None:
    gui = Gui(scene.target, scene, scene.registry, AnnotationStore(tmp_path / "a.sqlite"),
              api_url="http://127.0.0.1:9/")
    try:
        gui.select_run(RUN_ID)
        gui.coach.start_recording().join(60)
        out = recording_path(scene.registry.data_dir, RUN_ID)
        page = out.read_text()
        assert "__VISER_EMBED_DATA__" in page and len(page) > 100_000
        assert (f"(http://127.0.0.1:9/api/runs/{RUN_ID}/export/recording.html)"
                in gui.coach.record_status.content)
        assert gui.coach.record.disabled is False
    finally:
        gui.close()


def test_annotations_and_runs_made_elsewhere_reach_an_open_tab(scene: SceneView,
                                                                tmp_path: Path) -> None:
    from app.events import EventHub

    store = AnnotationStore(tmp_path / "a.sqlite")
    hub = EventHub()
    store.subscribe(lambda action, item: hub.publish("annotations", action, item))
    gui = Gui(scene.target, scene, scene.registry, store, events=hub)
    try:
        gui.select_run(RUN_ID)
        assert gui.notes.refresh_if_changed() is False
        assert not gui._take("annotations")
        store.add({"run": RUN_ID, "frame": 4, "label": "heel strike", "note": ""})
        store.add({"run": RUN_ID, "frame": 10, "frame_end": 15, "label": "turn", "note": ""})
        assert gui._take("annotations") and not gui._take("annotations")   # pushed, once
        assert gui.notes.refresh_if_changed() is True
        assert gui.playback.marks == ((4, "heel strike"), (10, "turn ▸"), (15, "◂"))
        sent = [(m.value, m.label) for m in gui.playback.slider._marks]
        assert sent == [(0, "0"), (4, "heel strike"), (10, "turn ▸"), (15, "◂"), (29, "29")]
        assert "frame 10–15: **turn**" in gui.notes.list.content
        assert gui.notes.refresh_if_changed() is False
        # a run written by a job appears in the run list and among the runs to compare
        source = scene.registry.data_dir / OTHER_FILE
        copy = source.with_name("zz-copy.run.npz")
        copy.write_bytes(source.read_bytes())
        try:
            assert gui.refresh_runs() is True
            assert "runs--zz-copy" in gui.run_select.options
            assert "runs--zz-copy" in gui.compare.boxes and scene.run.id == RUN_ID
        finally:
            copy.unlink()
        assert gui.refresh_runs() is True and "runs--zz-copy" not in gui.run_select.options
    finally:
        gui.close()


def test_the_jobs_tab_follows_every_job_from_the_event_feed(scene: SceneView,
                                                            tmp_path: Path) -> None:
    """A job started elsewhere shows in an open tab's Jobs tab with its progress and end: a
    tracking run links to the run, a failure says why in one line (escaped); a copy older than
    the one shown (a late listing, a replayed event) never sets a job back."""
    from pydantic import BaseModel

    from app.events import EventHub, connect
    from app.jobs import JobKind, JobManager
    from app.panels.jobs import jobs_table, keep_newer

    class Steps(BaseModel):
        steps: int = 3
        fail: bool = False

    def work(params: Steps, report) -> dict:
        for i in range(params.steps):
            report(i / params.steps, f"step {i + 1}/{params.steps}")
        if params.fail:
            from gpdmgraph.errors import InputError
            raise InputError("models/<bad>.npz: cannot read model file\nsecond line")
        return {"run": RUN_ID, "url": f"http://127.0.0.1:8000/?run={RUN_ID}"}

    store = AnnotationStore(tmp_path / "a.sqlite")
    hub = EventHub()
    jobs = JobManager({"work": JobKind("Work", Steps, work)}, progress_interval_s=0.0)
    connect(hub, store, jobs)
    earlier = jobs.start("work", {"steps": 1})
    jobs.wait(earlier.id, 10)
    gui = Gui(scene.target, scene, scene.registry, store, jobs=jobs, events=hub,
              api_url="http://127.0.0.1:8000/")
    try:
        # the tab opens on what already ran (a listing), then follows the feed
        assert f'data-job="{earlier.id}" data-state="done"' in gui.jobs.table.content
        assert gui._take("jobs") is False
        done = jobs.start("work", {"steps": 3})
        jobs.wait(done.id, 10)
        assert gui._take("jobs") and gui.jobs.refresh()
        shown = gui.jobs.table.content
        assert f'data-job="{done.id}" data-state="done"' in shown
        assert f'href="?run={RUN_ID}"' in shown and "100%" in shown
        failed = jobs.start("work", {"fail": True})
        jobs.wait(failed.id, 10)
        assert gui._take("jobs") and gui.jobs.refresh()
        shown = gui.jobs.table.content
        assert f'data-job="{failed.id}" data-state="failed"' in shown
        assert "models/&lt;bad&gt;.npz: cannot read model file second line" in shown
        assert "<bad>" not in shown
        # an old copy (the job queued) arriving now changes nothing
        stale = {**jobs.snapshot(failed.id), "state": "queued", "revision": 1}
        hub.publish("jobs", "queued", stale)
        assert gui._take("jobs") is False and gui.jobs.refresh() is False
        assert f'data-job="{failed.id}" data-state="failed"' in gui.jobs.table.content
    finally:
        gui.close()
        jobs.shutdown()
    copies: dict[str, dict] = {}
    assert keep_newer(copies, {"id": "a", "revision": 4, "state": "done"})
    assert not keep_newer(copies, {"id": "a", "revision": 4, "state": "running"})
    assert not keep_newer(copies, {"id": "a", "revision": 2, "state": "running"})
    assert copies["a"]["state"] == "done"
    many = [{"id": f"j{i}", "kind": "work", "state": "done", "progress": 1.0, "message": "",
             "result": None, "error": None, "created": float(i), "revision": 1}
            for i in range(12)]
    table = jobs_table(many, "http://127.0.0.1:8000/", shown=8)
    assert table.count("data-job=") == 8 and 'data-job="j11"' in table
    assert 'data-job="j3"' not in table and "4 more on the" in table
    assert 'href="http://127.0.0.1:8000/jobs"' in jobs_table([], "http://127.0.0.1:8000/")
