"""The viser GUI beside the scene: one time cursor (the frame slider) drives every view.

One :class:`Gui` per browser tab (built on the tab's ``client.gui``), so two people looking at
the app do not move each other's cursor. At the top: the run, the camera framings and playback
(:mod:`app.panels.playback`). Below, one tab per use, each a panel with its own frame handler:

* **Latent** (:mod:`app.panels.latent`): the frame's numbers, the layers, the picked pose;
* **Filter** (:mod:`app.panels.filter`): the weight histogram, the ESS over time and the live
  step-through of the filter;
* **Coach** (:mod:`app.panels.coach`): joint angles, the 2D overlay, the error over time, the
  overlay video export;
* **Notes** (:mod:`app.panels.notes`): annotations;
* **Jobs** (:mod:`app.panels.jobs`): the background jobs, whoever started them, as they run.
"""

from __future__ import annotations

import logging
import threading

import viser

from app.colors import (
    CANDIDATE_RGB,
    COMPARE_RGB,
    LIT_RGB,
    PICKED_RGB,
    TRACKED_RGB,
    TRAJECTORY_RGB,
    TRUTH_RGB,
    swatch_legend,
)
from app.events import EventHub
from app.layout import VIEWS
from app.panels import Context, ExportStarter
from app.panels.coach import CoachPanel
from app.panels.compare import ComparePanel
from app.panels.filter import FilterPanel
from app.panels.jobs import JobsPanel
from app.panels.latent import LatentPanel
from app.panels.link import LinkPanel, LinkState
from app.panels.notes import NotesPanel
from app.panels.playback import PlaybackPanel
from app.runs import Registry, RunData
from app.scene import SceneView
from app.store import AnnotationStore

log = logging.getLogger(__name__)

WATCH_EVERY_S = 1.0
"""How often an open tab looks for new runs and annotations without an event hub."""
PUSHED_WITHIN_S = 0.2
"""How soon an open tab shows a change the event hub announced."""


class Gui:
    """The controls of one tab; the panels are rebuilt in place when another run is selected."""

    def __init__(self, target: viser.ViserServer | viser.ClientHandle, scene: SceneView,
                 registry: Registry, store: AnnotationStore, jobs=None,
                 start_export: ExportStarter | None = None, api_url: str = "",
                 events: EventHub | None = None):
        self.ctx = Context(target, scene, registry, store, jobs, start_export, api_url)
        self.scene = scene
        self.registry = registry
        self._ready = False
        gui = target.gui
        gui.configure_theme(control_width="large", dark_mode=False)
        run_ids = registry.run_ids() or ["(no runs)"]
        self.run_select = gui.add_dropdown("Run", tuple(run_ids), initial_value=run_ids[0])
        self.view = gui.add_button_group("View", VIEWS, hint="frame the body, the latent "
                                         "islands, or look through the video camera")
        self.legend = gui.add_html("")
        self.compare = ComparePanel(self.ctx, self.compare_runs)
        self.playback = PlaybackPanel(self.ctx)
        self.link = LinkPanel(self.ctx, self.apply_link, self.link_state, registry.run_ids,
                              VIEWS)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Latent"):
            self.latent = LatentPanel(self.ctx)
        with tabs.add_tab("Filter"):
            self.filter = FilterPanel(self.ctx, self.playback)
        with tabs.add_tab("Coach"):
            self.coach = CoachPanel(self.ctx)
        with tabs.add_tab("Notes"):
            self.notes = NotesPanel(self.ctx, self.playback)
        with tabs.add_tab("Jobs"):
            self.jobs = JobsPanel(self.ctx)
        self.panels = (self.latent, self.filter, self.coach, self.notes)
        self._frame_handlers = (self.latent.on_frame, self.filter.on_frame, self.coach.on_frame)
        self.view.on_click(lambda event: scene.set_view(event.target.value))
        self.run_select.on_update(lambda _: self.select_run(self.run_select.value))
        scene.on_frame(self._frame_changed)
        if registry.run_ids():
            self.select_run(run_ids[0])
        self.link.start()
        self._run_ids = tuple(registry.run_ids())
        self._changed = {topic: threading.Event() for topic in ("annotations", "runs", "jobs")}
        self._unsubscribe = None
        if events is not None:
            self._unsubscribe = events.subscribe(self._event)
        self.jobs.reload()  # after subscribing: a job changed in between arrives either way
        self.jobs.refresh()
        if hasattr(target, "client_id"):
            threading.Thread(target=self._watch, args=(events is not None,),
                             name="gpdmgraph-watch", daemon=True).start()

    def select_run(self, run_id: str) -> None:
        if run_id not in self.registry.run_ids():
            return
        self.filter.close()
        # Under the scene's lock, as every frame change's handlers run: a frame change from
        # another thread (a link's frame, the slider) cannot write this tab's numbers from the
        # panels of the run before, after these have been rebuilt.
        with self.scene.lock:
            self._ready = False  # the scene's first frame comes before this tab's plots exist
            run = self.scene.set_run(run_id)
            self.playback.set_run(run)
            self.compare.set_run(run)
            for panel in self.panels:
                panel.set_run(run)
            self.legend.content = scene_legend(run, [])
            self._ready = True
            self._frame_changed(self.scene.frame)

    def compare_runs(self, run_ids: list[str]) -> None:
        """Show these other runs of the capture beside the selected one."""
        with self.scene.lock:  # see select_run
            run = self.scene.run
            if run is None:
                return
            self._ready = False
            compared = self.scene.set_compared(run_ids)
            self.coach.set_run(run)
            self.legend.content = scene_legend(run, compared)
            self._ready = True
            self._frame_changed(self.scene.frame)

    def apply_link(self, state: LinkState) -> None:
        """Go where a link points: its run, compared runs, frame and view (all of it under the
        scene's lock, so the watcher's refresh of the run list cannot undo half of it)."""
        with self.scene.lock:
            if state.run is not None and (self.scene.run is None
                                          or state.run != self.scene.run.id):
                self.run_select.value = state.run      # selects it (the dropdown's callback)
                if self.scene.run is None or self.scene.run.id != state.run:
                    self.select_run(state.run)
            if state.compare:
                self.compare.select(list(state.compare))
            if state.frame is not None:
                self.playback.go_to(state.frame)
            if state.view is not None:
                self.scene.set_view(state.view)

    def link_state(self) -> LinkState:
        run = self.scene.run
        if run is None:
            return LinkState()
        return LinkState(run.id, self.scene.frame, self.scene.view_name,
                         tuple(self.compare.selected()))

    def _frame_changed(self, t: int) -> None:
        run = self.scene.run
        if run is None or not self._ready:
            return
        for handler in self._frame_handlers:
            handler(run, t)

    def _event(self, event) -> None:
        """An event of the app's hub (:mod:`app.events`), on the publisher's thread: only
        flag it (and keep a job's copy); the watcher redraws."""
        if event.topic == "jobs" and not self.jobs.take(event.data):
            return
        if event.topic in self._changed:
            self._changed[event.topic].set()

    def _watch(self, pushed: bool) -> None:
        """Keep the open tab current: new or removed runs in the run list, annotations made
        elsewhere on the timeline, the jobs' progress. With the app's event hub, within
        :data:`PUSHED_WITHIN_S` of an event; without one (a script's server), polled every
        :data:`WATCH_EVERY_S` (a listing of the data folder and one SQLite query)."""
        while not self.ctx.stop.wait(PUSHED_WITHIN_S if pushed else WATCH_EVERY_S):
            try:
                if not pushed or self._take("runs"):
                    self.refresh_runs()
                if not pushed or self._take("annotations"):
                    self.notes.refresh_if_changed()
                if not pushed:
                    self.jobs.reload()
                if not pushed or self._take("jobs"):
                    self.jobs.refresh()
            except Exception:  # a failed refresh is logged and retried at the next one
                log.exception("refreshing the runs, annotations and jobs failed")

    def _take(self, topic: str) -> bool:
        flag = self._changed[topic]
        if flag.is_set():
            flag.clear()
            return True
        return False

    def refresh_runs(self) -> bool:
        """Offer the runs now in the data folder; returns whether the list changed."""
        ids = tuple(self.registry.run_ids())
        if ids == self._run_ids:
            return False
        # on the watcher's thread: the compared runs it keeps are read and set again in one
        # step, so a link's compare= that lands meanwhile is not dropped
        with self.scene.lock:
            self._run_ids = ids
            current = self.scene.run.id if self.scene.run is not None else None
            self.run_select.options = ids or ("(no runs)",)
            if current is None and ids:
                self.select_run(ids[0])
            elif current is not None:
                self.compare.set_run(self.scene.run)
                self.compare.select([c.id for c in self.scene.compared])
        return True

    def close(self) -> None:
        self.ctx.stop.set()
        if self._unsubscribe is not None:
            self._unsubscribe()
        self.filter.close()


def scene_legend(run: RunData, compared: list[RunData]) -> str:
    """HTML legend of every colour in the 3D scene (particles: see the Filter tab's scale)."""
    entries = [("tracked body", TRACKED_RGB, "fill")]
    if run.truth is not None:
        entries.append(("ground truth (see-through)", TRUTH_RGB, "fill"))
    entries += [(f"{other.id}", rgb, "fill")
                for other, rgb in zip(compared, COMPARE_RGB, strict=False)]
    entries += [("picked pose", PICKED_RGB, "fill"), ("learned trajectory", TRAJECTORY_RGB,
                                                      "line"),
                ("candidate", CANDIDATE_RGB, "fill"), ("jump this frame", LIT_RGB, "line"),
                ("estimate trail", TRACKED_RGB, "line")]
    return swatch_legend(entries)
