"""The 3D scene's controls as a new user met them (the review of 2026-12-21): the
step-through's "Finish frame" said "1000 particles around the start pose" under "live frame 2,
stage mapping", the line meant for the filter's start, after three frames; "Go to frame" kept
showing 0 after a scrub to frame 40; a range ending before the cursor was refused in the
store's field names."""

from __future__ import annotations

import numpy as np
import pytest
import viser
from app_fixtures import RUN_ID, make_data

from app.gui import Gui
from app.runs import Registry
from app.scene import SceneView
from app.stepper import LiveStepper
from app.store import AnnotationStore


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    data = make_data(tmp_path_factory.mktemp("stepper"))
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    view = SceneView(server, Registry(data))
    view.set_run(RUN_ID)
    yield view
    server.stop()


def test_finish_frame_says_the_frames_ess_and_jumps(scene: SceneView) -> None:
    staged, whole = LiveStepper(scene), LiveStepper(scene)
    try:
        staged.start(scene.run, seed=3)
        whole.start(scene.run, seed=3)
        for frame in range(3):
            stages = [staged.next_stage()["explain"] for _ in range(5)]
            info = whole.finish_frame()
            said = info["explain"]
            p = scene.run.n_particles
            assert (info["frame"], said.stage) == (frame, "frame")
            # the same seed, stage by stage: the frame's ESS is its likelihood stage's
            assert said.numbers["ess"] == pytest.approx(stages[0].numbers["ess"])
            assert said.numbers["jumped"] == stages[2].numbers["jumped"]
            assert 1.0 <= said.numbers["ess"] < p
            assert said.lines == [
                f"ran all five stages of frame {frame}",
                "the frame's edges and silhouette weighted the particles: ESS "
                f"{stages[0].numbers['ess']:.1f} of {p}",
                f"{int(stages[2].numbers['jumped'])} of {p} particles jumped to another "
                "latent space"]
        # finishing a frame begun stage by stage names the stages it ran
        whole.next_stage()
        said = whole.finish_frame()["explain"]
        assert said.lines[0] == ("ran resampling, inter_transition, intra_transition, mapping "
                                 "of frame 3")
    finally:
        staged.close()
        whole.close()


def test_finished_frames_reach_the_live_ess_curve(scene: SceneView, tmp_path) -> None:
    gui = Gui(scene.target, scene, scene.registry, AnnotationStore(tmp_path / "a.sqlite"))
    try:
        gui.select_run(RUN_ID)
        gui.filter.live(None, "start")
        said = [gui.filter.live(None, "frame")["explain"].numbers["ess"] for _ in range(2)]
        live = np.asarray(gui.filter.ess_plot.data[3], dtype=np.float64)
        # the live curve showed points only for frames stepped stage by stage
        np.testing.assert_allclose(live[:2], said)
        assert np.isnan(live[2:]).all()
    finally:
        gui.close()


def test_go_to_frame_follows_the_cursor(scene: SceneView, tmp_path) -> None:
    gui = Gui(scene.target, scene, scene.registry, AnnotationStore(tmp_path / "a.sqlite"))
    try:
        gui.select_run(RUN_ID)
        playback = gui.playback
        playback.slider.value = 7  # a scrub
        assert (scene.frame, playback.goto.value) == (7, 7)
        playback.step(2)
        assert (scene.frame, playback.goto.value) == (9, 9)
        playback.goto.value = 0  # typing 0 now goes back to frame 0
        assert (scene.frame, playback.slider.value) == (0, 0)
        playback.goto.value = 500  # past the end: the cursor's frame, shown as it is
        last = scene.run.n_frames - 1
        assert (scene.frame, playback.goto.value) == (last, last)
    finally:
        gui.close()


class _Client:
    def __init__(self) -> None:
        self.said: list[tuple[str, str]] = []

    def add_notification(self, title: str, body: str, color: str = "") -> None:
        self.said.append((title, body))


def test_a_range_ending_before_the_cursor_is_said_in_the_tabs_words(scene: SceneView,
                                                                    tmp_path) -> None:
    store = AnnotationStore(tmp_path / "a.sqlite")
    gui = Gui(scene.target, scene, scene.registry, store)
    try:
        gui.select_run(RUN_ID)
        gui.playback.slider.value = 6
        gui.notes.end.value = 3
        client = _Client()
        gui.notes.add_annotation(client)
        # it said "field 'frame_end' must be >= 'frame'": names the tab does not show
        assert client.said == [("Annotation not added", "Range end 3 is before the cursor's "
                                "frame 6: a range starts at the cursor (Range end -1: no "
                                "range)")]
        assert store.list(RUN_ID) == []
        gui.notes.end.value = 9
        gui.notes.add_annotation(client)
        assert [(a.frame, a.frame_end) for a in store.list(RUN_ID)] == [(6, 9)]
    finally:
        gui.close()


def test_a_link_to_a_run_that_is_not_served_says_so(scene: SceneView, tmp_path) -> None:
    # a link to a run renamed or deleted since opened the first run without a word: it looked
    # like the link showing another run
    from app.panels.link import unknown_runs

    assert unknown_runs("http://h:1/?run=gone&frame=3&compare=runs--r,old", [RUN_ID]) == [
        "gone", "old"]
    assert unknown_runs(f"?run={RUN_ID}&compare=", [RUN_ID]) == []
    gui = Gui(scene.target, scene, scene.registry, AnnotationStore(tmp_path / "a.sqlite"))
    try:
        client = _Client()
        gui.link.notify = client.add_notification
        gui.link._base = "http://127.0.0.1:8001/"  # a link pasted into the Link box
        gui.link.box.value = "http://127.0.0.1:8001/?run=gone&frame=3"  # runs its callback
        assert client.said == [("Run not found", "The link names 'gone', which this app does "
                                "not serve (no such run in its data folder); showing "
                                f"'{RUN_ID}'.")]
        assert (gui.scene.run.id, gui.scene.frame) == (RUN_ID, 3)  # the rest of it applies
        client.said.clear()
        gui.link.box.value = f"http://127.0.0.1:8001/?run={RUN_ID}&frame=4"
        assert client.said == [] and gui.scene.frame == 4
    finally:
        gui.close()


def test_the_ess_plot_keeps_its_legend_short_and_its_top_tick_inside(scene: SceneView,
                                                                    tmp_path) -> None:
    # the resampling rule, a sentence, was the dashed line's legend entry: it wrapped over four
    # lines under the plot; and the top of the y range sat 2 % over P, cutting "1,000" in half
    from app.panels.filter import RULE_LABEL

    gui = Gui(scene.target, scene, scene.registry, AnnotationStore(tmp_path / "a.sqlite"))
    try:
        gui.select_run(RUN_ID)
        plot = gui.filter.ess_plot
        labels = [series["label"] for series in plot.series]
        assert labels[2] == RULE_LABEL and max(len(label) for label in labels) <= 30
        p = scene.run.n_particles
        assert plot.scales["y"]["range"] == [0.0, p * 1.1]
        assert gui.filter.ess_rule.content == (
            f"*{RULE_LABEL}*: resampled when ESS < {p}: every frame; weights by "
            "likelihood^0.5 (tracked), ^1 (lost)")
        folder = gui.filter._ess_folder
        assert list(folder._children.values()) == [plot, gui.filter.ess_rule]
        gui.select_run(RUN_ID)  # rebuilt for a run: one plot and one rule line, not two
        assert list(folder._children.values()) == [gui.filter.ess_plot, gui.filter.ess_rule]
    finally:
        gui.close()


def test_the_step_through_tells_links_from_jumps(demo_data) -> None:
    """The demo's first pose continues where its training take ends, so particles seeded there
    sit at their space's last frame and go on through its link at the first inter-transition:
    the step-through said they all "jumped to another latent space" (356 of 1000 in the
    full-size demo), as if the candidates had sent them."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        view = SceneView(server, Registry(demo_data.data_dir))
        view.set_run(demo_data.run_id)
        stepper = LiveStepper(view)
        try:
            stepper.start(view.run)
            stepper.next_stage()  # likelihood
            stepper.next_stage()  # resampling
            before = stepper.state
            model = stepper.filter.model
            at_end = model.at_space_end(before.space, before.z)
            inter = stepper.next_stage()["explain"]
            moved = before.space != stepper.state.space
            assert inter.stage == "inter_transition" and inter.numbers["jumped"] == moved.sum()
            assert inter.numbers["through_links"] == np.count_nonzero(moved & at_end) > 0
            candidates = int(moved.sum() - np.count_nonzero(moved & at_end))
            assert inter.lines[1] == (f"{int(inter.numbers['through_links'])} of them went on "
                                      f"through a link at their space's end, {candidates} by a "
                                      "candidate's jump")
        finally:
            stepper.close()
    finally:
        server.stop()
