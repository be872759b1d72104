"""The viser GUI beside the scene: one time cursor (the frame slider) drives every view.

One :class:`Gui` per browser tab (built on the tab's ``client.gui``), so two people looking at
the app do not move each other's cursor. At the top: the run, the camera framings and playback
(slider with annotation marks, play/pause, step, jump by N, go to frame, speed presets, loop
over a frame range). Below, one tab per use:

* **Latent**: the frame's numbers, the layers, the pose of a clicked latent point or particle;
* **Filter**: the weight histogram of the frame, the ESS over time (degenerate frames marked),
  and the live step-through of the filter from the truth or a training pose of the model;
* **Coach**: joint angles (tracked and true), the 2D overlay, the error over time, the overlay
  video export with progress;
* **Notes**: annotations (add at the cursor, previous/next).

Keys in the 3D page: ``,`` / ``.`` step one frame (with Shift ten), Space plays and pauses
(viser keeps W/A/S/D/Q/E and the arrows for the camera).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import viser

from app.angles import angles_table, joint_angles
from app.plots import degenerate_frames, weight_histogram
from app.runs import Registry
from app.scene import LAYERS, VIEWS, Pick, SceneView
from app.stepper import LiveStepper
from app.store import AnnotationError, AnnotationStore
from gpdmgraph.errors import InputError

SPEEDS = ("0.25x", "0.5x", "1x", "2x")
INIT_CHOICES = ("truth at frame 0", "training frame", "picked pose")
_PALETTE = ("#e07820", "#2860c0", "#30a050", "#a030a0", "#c03030", "#606060")
_NUMERIC_X = {"x": {"time": False, "auto": True}}
_CURSOR_SERIES = {"label": "cursor", "stroke": "#000000", "width": 0,
                  "points": {"show": True, "size": 9, "fill": "#000000"}}

ExportStarter = Callable[[str], str]
"""Starts the overlay export of a run id in the background, returns the job id."""


class Gui:
    """The controls of one tab; the panels are rebuilt in place when another run is selected."""

    def __init__(self, target: viser.ViserServer | viser.ClientHandle, scene: SceneView,
                 registry: Registry, store: AnnotationStore, jobs=None,
                 start_export: ExportStarter | None = None):
        self.target = target
        self.scene = scene
        self.registry = registry
        self.store = store
        self.jobs = jobs
        self.start_export = start_export
        self.playing = False
        self._stop = threading.Event()
        self._frame_lock = threading.RLock()
        """Serialises reading the frame slider and acting on it: viser runs a client's callbacks
        on a thread pool, so two hotkeys pressed quickly would otherwise both read the same frame,
        and a callback that read an older value during a drag could show it after a newer one.
        Re-entrant, because setting the slider from the server runs its callback at once."""
        self._angles: tuple[np.ndarray, np.ndarray | None] | None = None
        self._ready = False
        gui = target.gui
        gui.configure_theme(control_width="large", dark_mode=False)
        run_ids = registry.run_ids() or ["(no runs)"]
        self.run_select = gui.add_dropdown("Run", tuple(run_ids), initial_value=run_ids[0])
        self.view = gui.add_button_group("View", VIEWS, hint="frame the body, the latent "
                                         "islands, or look through the video camera")
        with gui.add_folder("Playback"):
            self.slider = gui.add_slider("Frame", 0, 1, 1, 0)
            self.play = gui.add_button("▶ play", hint="play / pause (Space)")
            self.transport = gui.add_button_group("Step", ("◀ N", "◀ 1", "1 ▶", "N ▶"),
                                                  hint="one frame (, and .) or N frames "
                                                       "(Shift+, and Shift+.)")
            self.jump = gui.add_number("N (jump)", 10, min=1, step=1)
            self.goto = gui.add_number("Go to frame", 0, min=0, step=1)
            self.speed = gui.add_button_group("Speed", SPEEDS)
            self.speed.value = "1x"
            self.loop = gui.add_checkbox("Loop", True)
            self.loop_range = gui.add_multi_slider("Loop range", 0, 1, 1, (0, 1), min_range=0)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Latent"):
            self.stats = gui.add_markdown("")
            self.pick_info = gui.add_markdown("Click a latent island to see the pose of the "
                                              "learned point or particle nearest the click.")
            self.pick_clear = gui.add_button("Clear picked pose", disabled=True)
            with gui.add_folder("Layers"):
                self.layers = {name: gui.add_checkbox(_layer_label(name), True)
                               for name in LAYERS}
        with tabs.add_tab("Filter"):
            with gui.add_folder("Step-through (live filter)"):
                self.live_init = gui.add_dropdown("Start from", INIT_CHOICES,
                                                  initial_value=INIT_CHOICES[0])
                self.live_frame = gui.add_slider("Training frame", 0, 1, 1, 0, visible=False)
                self.live_start = gui.add_button("Start live filter")
                self.live_next = gui.add_button("Next stage ▶", disabled=True)
                self.live_frame_btn = gui.add_button("Finish frame ▶▶", disabled=True)
                self.live_status = gui.add_markdown("Runs the filter on this run's capture, "
                                                    "one stage at a time.")
            self.filter_stats = gui.add_markdown("")
            self.hist = None
            self._hist_folder = gui.add_folder("Weights of this frame", expand_by_default=True)
            self.ess_plot = None
            self._ess_folder = gui.add_folder("ESS over time", expand_by_default=True)
        with tabs.add_tab("Coach"):
            self.angles = gui.add_markdown("")
            self.overlay = gui.add_image(np.zeros((240, 320, 3), np.uint8),
                                         label="video + bodies", format="jpeg")
            self.plot = None
            self._plot_folder = gui.add_folder("Error over time", expand_by_default=True)
            with gui.add_folder("Export"):
                self.export = gui.add_button("Make overlay MP4")
                self.export_bar = gui.add_progress_bar(0.0, visible=False)
                self.export_status = gui.add_markdown("")
        with tabs.add_tab("Notes"):
            self.ann_label = gui.add_text("Label", "tracking lost")
            self.ann_note = gui.add_text("Note", "")
            self.ann_end = gui.add_number("Range end (frame, -1 = none)", -1, min=-1, step=1)
            self.ann_add = gui.add_button("Add at cursor")
            self.ann_prev = gui.add_button("◀ previous annotation")
            self.ann_next = gui.add_button("next annotation ▶")
            self.ann_list = gui.add_markdown("")
        self.stepper = LiveStepper(scene)
        self._wire()
        self._player = threading.Thread(target=self._play_loop, name="gpdmgraph-play",
                                        daemon=True)
        self._player.start()
        if registry.run_ids():
            self.select_run(run_ids[0])

    # -- wiring -----------------------------------------------------------------------------

    def _wire(self) -> None:
        self.slider.on_update(lambda _: self._show_slider_frame())
        self.play.on_click(lambda _: self.toggle_play())
        self.transport.on_click(lambda event: self._transport(event.target.value))
        self.goto.on_update(lambda _: self.go_to(int(self.goto.value)))
        self.view.on_click(lambda event: self.scene.set_view(event.target.value))
        self.run_select.on_update(lambda _: self.select_run(self.run_select.value))
        for name, box in self.layers.items():
            box.on_update(lambda event, name=name: self.scene.set_layer(name, event.target.value))
        self.pick_clear.on_click(lambda _: self.scene.clear_pick())
        self.scene.on_pick(self._picked)
        self.ann_add.on_click(lambda event: self.add_annotation(event.client))
        self.ann_prev.on_click(lambda _: self.goto_annotation(-1))
        self.ann_next.on_click(lambda _: self.goto_annotation(1))
        self.live_init.on_update(lambda _: self._live_init_changed())
        self.live_start.on_click(lambda event: self.live(event.client, "start"))
        self.live_next.on_click(lambda event: self.live(event.client, "stage"))
        self.live_frame_btn.on_click(lambda event: self.live(event.client, "frame"))
        self.export.on_click(lambda event: self._export(event.client))
        self.scene.on_frame(self._frame_changed)
        gui = self.target.gui
        keys = ((",", None, -1), (".", None, 1), (",", "shift", -10), (".", "shift", 10))
        for key, modifier, delta in keys:
            command = gui.add_command(f"step {delta:+d}", hotkey=key, modifier=modifier)
            command.on_trigger(lambda _, delta=delta: self.step(delta))
        gui.add_command("play / pause", hotkey="space").on_trigger(lambda _: self.toggle_play())

    def select_run(self, run_id: str) -> None:
        if run_id not in self.registry.run_ids():
            return
        self.stepper.close()
        self._ready = False  # the scene's first frame comes before this tab's plots exist
        run = self.scene.set_run(run_id)
        self.playing = False
        self.play.label = "▶ play"
        last = max(run.n_frames - 1, 1)
        self.slider.max = last
        self.slider.value = 0
        self.goto.max = run.n_frames - 1
        self.loop_range.max = last
        self.loop_range.value = (0, last)
        self.layers["truth"].disabled = run.truth is None
        self.layers["camera"].disabled = run.bundle_path is None
        estimate = joint_angles(run.arrays["estimate_markers"])
        self._angles = (estimate, None if run.truth is None else joint_angles(run.truth))
        self._setup_live(run)
        self.live_next.disabled = True
        self.live_frame_btn.disabled = True
        self.refresh_annotations()
        self._build_plot()
        self._build_filter_plots(run)
        self._ready = True
        self._frame_changed(self.scene.frame)

    # -- playback ---------------------------------------------------------------------------

    def _show_slider_frame(self) -> None:
        """Show the slider's frame, read under the lock, so the last callback to run shows the
        slider's latest value."""
        with self._frame_lock:
            self.scene.show_frame(int(self.slider.value))

    def step(self, delta: int) -> None:
        run = self.scene.run
        if run is None:
            return
        with self._frame_lock:
            self.slider.value = int(min(max(self.slider.value + delta, 0), run.n_frames - 1))

    def go_to(self, t: int) -> None:
        run = self.scene.run
        if run is not None:
            self.slider.value = int(min(max(t, 0), run.n_frames - 1))

    def _transport(self, value: str) -> None:
        n = max(int(self.jump.value), 1)
        self.step({"◀ N": -n, "◀ 1": -1, "1 ▶": 1, "N ▶": n}[value])

    def toggle_play(self) -> None:
        self.playing = not self.playing
        self.play.label = "❚❚ pause" if self.playing else "▶ play"

    def next_play_frame(self, t: int) -> int | None:
        """The frame after t while playing: within the loop range when looping (wrapping to
        its start), else the next frame; None at the end without looping."""
        run = self.scene.run
        lo, hi = (int(v) for v in self.loop_range.value)
        hi = min(hi, run.n_frames - 1)
        if self.loop.value:
            return lo if t >= hi or t < lo else t + 1
        return t + 1 if t + 1 < run.n_frames else None

    def _play_loop(self) -> None:
        while not self._stop.is_set():
            run = self.scene.run
            if not self.playing or run is None:
                time.sleep(0.05)
                continue
            fps = float(run.header.get("settings", {}).get("fps", 60.0) or 60.0)
            speed = float(str(self.speed.value).rstrip("x"))
            started = time.perf_counter()
            with self._frame_lock:
                t = self.next_play_frame(int(self.slider.value))
                if t is not None:
                    self.slider.value = t
            if t is None:
                self.toggle_play()
                continue
            time.sleep(max(0.0, 1.0 / (fps * speed) - (time.perf_counter() - started)))

    def close(self) -> None:
        self._stop.set()
        self.stepper.close()

    # -- per frame --------------------------------------------------------------------------

    def _frame_changed(self, t: int) -> None:
        run = self.scene.run
        if run is None or not self._ready:
            return
        a = run.arrays
        error = "n/a (no truth)" if run.error_mm is None else f"{run.error_mm[t]:.1f} mm"
        counts = run.particles_per_space(t)
        jumps = a["jumps"][t]
        moved = int(jumps.sum() - np.trace(jumps))
        head = f"**frame** {t} / {run.n_frames - 1} (source frame {int(a['frame_numbers'][t])})"
        ess = f"**ESS** {a['ess'][t]:.1f} of {run.n_particles}"
        spaces = "**particles per space** " + ", ".join(f"{k}: {c}"
                                                       for k, c in enumerate(counts))
        self.stats.content = "  \n".join([head, f"**error** {error}", ess, spaces,
                                          f"**jumps this frame** {moved}"])
        top = float(a["particles_weight"][t].max())
        self.filter_stats.content = "  \n".join([
            head, ess, f"**largest weight** {top:.3g} ({top * run.n_particles:.1f}× uniform)",
            spaces, f"**jumps this frame** {moved}"])
        estimate, truth = self._angles
        self.angles.content = (f"**joint angles, frame {t}** (degrees)\n\n"
                               + angles_table(estimate[t], None if truth is None else truth[t]))
        if self.scene.overlay_image is not None:
            self.overlay.image = self.scene.overlay_image
        if self.plot is not None:
            self.plot.data = (self._plot_x, *self._plot_ys, self._cursor(self._plot_ys, t))
        if self.hist is not None:
            self.hist.data = weight_histogram(a["particles_weight"][t])
        if self.ess_plot is not None:
            x, ess_series, marked = self._ess_data
            self.ess_plot.data = (x, ess_series, marked, self._cursor([ess_series], t))

    def _cursor(self, ys: list[np.ndarray], t: int) -> np.ndarray:
        cursor = np.full_like(ys[0], np.nan)
        if t < len(cursor):
            cursor[t] = ys[min(self._plot_current, len(ys) - 1)][t]
        return cursor

    def _build_plot(self) -> None:
        """Error over time of every run (NaN-padded to the longest), with a cursor point."""
        curves = []
        for run_id in self.registry.run_ids():
            try:
                run = self.registry.run(run_id)
            except Exception:  # an unreadable run is listed with its error on the run page
                continue
            if run.error_mm is not None:
                curves.append((run_id, run.error_mm))
        if self.plot is not None:
            self.plot.remove()
            self.plot = None
        self._plot_current = next((i for i, (rid, _) in enumerate(curves)
                                   if rid == self.run_select.value), 0)
        if not curves:
            return
        length = max(len(c) for _, c in curves)
        x = np.arange(length, dtype=np.float64)
        ys = [np.pad(c.astype(np.float64), (0, length - len(c)), constant_values=np.nan)
              for _, c in curves]
        self._plot_x = x
        self._plot_ys = ys
        series = [{"label": "frame"}]
        series += [{"label": rid, "stroke": _PALETTE[i % len(_PALETTE)], "width": 1.5}
                   for i, (rid, _) in enumerate(curves)]
        series.append(_CURSOR_SERIES)
        with self._plot_folder:
            self.plot = self.target.gui.add_uplot(
                data=(x, *ys, self._cursor(ys, 0)), series=tuple(series), title="error (mm)",
                aspect=1.6, legend={"show": True}, scales=_NUMERIC_X)

    def _build_filter_plots(self, run) -> None:
        """The weight histogram (log10 of P times the weight; 0 = uniform) and the ESS over
        time with the frames below half the particles marked."""
        for name in ("hist", "ess_plot"):
            if getattr(self, name) is not None:
                getattr(self, name).remove()
                setattr(self, name, None)
        ess = run.arrays["ess"].astype(np.float64)
        x = np.arange(run.n_frames, dtype=np.float64)
        marked = np.where(degenerate_frames(ess, run.n_particles), ess, np.nan)
        self._ess_data = (x, ess, marked)
        with self._hist_folder:
            self.hist = self.target.gui.add_uplot(
                data=weight_histogram(run.arrays["particles_weight"][0]),
                series=({"label": "log10(P·w)"},
                        {"label": "particles", "stroke": "#2860c0", "width": 1.5,
                         "fill": "rgba(40, 96, 192, 0.3)"}),
                title="weight histogram (0 = uniform 1/P)", aspect=2.0,
                legend={"show": False}, scales=_NUMERIC_X)
        with self._ess_folder:
            self.ess_plot = self.target.gui.add_uplot(
                data=(x, ess, marked, self._cursor([ess], 0)),
                series=({"label": "frame"},
                        {"label": "ESS", "stroke": "#2860c0", "width": 1.5},
                        {"label": f"< {run.n_particles // 2}", "stroke": "#c03030",
                         "width": 0, "points": {"show": True, "size": 6, "fill": "#c03030"}},
                        _CURSOR_SERIES),
                title=f"ESS of {run.n_particles} (resampled every frame)", aspect=2.0,
                legend={"show": True},
                scales={**_NUMERIC_X, "y": {"auto": False, "range": [0, run.n_particles]}})

    # -- picking ----------------------------------------------------------------------------

    def _picked(self, pick: Pick | None) -> None:
        if pick is None:
            self.pick_info.content = "No picked pose."
            self.pick_clear.disabled = True
            return
        drawn = ("shown in blue beside the tracked body" if pick.markers is not None
                 else "no model to decode it")
        self.pick_info.content = f"**picked** {pick.describe()}  \n{drawn}"
        self.pick_clear.disabled = False

    # -- step-through -----------------------------------------------------------------------

    def _setup_live(self, run) -> None:
        """Training frames of the run's model for the initial pose; truth when the capture
        has it, else a training frame."""
        self._training = self.stepper.training_poses(run)
        n = 0 if self._training is None else len(self._training[0])
        self.live_frame.max = max(n - 1, 1)
        self.live_frame.value = 0
        if run.truth is None and n:
            self.live_init.value = "training frame"
        self._live_init_changed()

    def _live_init_changed(self) -> None:
        self.live_frame.visible = self.live_init.value == "training frame"

    def live(self, client, action: str) -> dict | None:
        """``start`` a live filter (from the chosen initial pose), run the next ``stage`` or
        finish the ``frame``; shows what ran."""
        run = self.scene.run
        if run is None:
            return None
        self.playing = False
        self.play.label = "▶ play"
        # the time cursor goes to the frame the live filter works on (before it draws)
        if action == "start":
            self.slider.value = 0
        elif self.stepper.filter is not None and not self.stepper.filter.done:
            self.slider.value = min(self.stepper.filter.frame, run.n_frames - 1)
        try:
            if action == "start":
                choice = self.live_init.value
                if choice == "truth at frame 0":
                    info = self.stepper.start(run)
                elif choice == "training frame":
                    info = self.stepper.start(run, training_frame=int(self.live_frame.value))
                else:
                    picked = self.scene.picked
                    if picked is None or picked.pose is None:
                        raise InputError("pick a latent point first (click a latent island)")
                    info = self.stepper.start(run, pose=picked.pose)
            elif action == "stage":
                info = self.stepper.next_stage()
            else:
                info = self.stepper.finish_frame()
        except (InputError, ImportError) as exc:
            self.live_status.content = f"**cannot step**: {exc}"
            return None
        self.live_next.disabled = False
        self.live_frame_btn.disabled = False
        self.live_status.content = (f"**live frame** {info['frame']}  \n**stage** "
                                    f"{info['stage']} ({info['ms']:.1f} ms)  \n"
                                    f"**started from** {info['start']}  \n"
                                    f"**ESS** {info['ess']:.1f}  \n"
                                    f"**speed scale** {info['speed']:.2f} ± "
                                    f"{info['speed_spread']:.2f}")
        return info

    # -- export -----------------------------------------------------------------------------

    def _export(self, client) -> None:
        run = self.scene.run
        if run is None or self.start_export is None:
            return
        try:
            job_id = self.start_export(run.id)
        except InputError as exc:
            self.export_status.content = f"**cannot export**: {exc}"
            return
        self.export.disabled = True
        self.export_bar.visible = True
        threading.Thread(target=self._watch_export, args=(job_id, run.id), daemon=True,
                         name="gpdmgraph-export-watch").start()

    def _watch_export(self, job_id: str, run_id: str) -> None:
        while not self._stop.is_set():
            job = self.jobs.get(job_id)
            self.export_bar.value = 100.0 * job.progress
            self.export_status.content = job.message
            if job.state not in ("queued", "running"):
                break
            time.sleep(0.2)
        self.export.disabled = False
        self.export_bar.visible = False
        if job.state == "done":
            self.export_status.content = (f"[download the overlay MP4](/api/runs/{run_id}/export/"
                                          f"overlay.mp4) (from the REST server)")
        else:
            self.export_status.content = f"**export {job.state}**: {job.error}"

    # -- annotations ------------------------------------------------------------------------

    def refresh_annotations(self) -> None:
        run = self.scene.run
        if run is None:
            return
        items = self.store.list(run.id)
        self.slider.marks = tuple((a.frame, a.label) for a in items) or None
        lines = [f"- frame {a.frame}" + (f"–{a.frame_end}" if a.frame_end is not None else "")
                 + f": **{a.label}** {a.note}" for a in items]
        self.ann_list.content = "\n".join(lines) or "no annotations yet"

    def add_annotation(self, client) -> None:
        run = self.scene.run
        if run is None:
            return
        end = int(self.ann_end.value)
        fields = {"run": run.id, "frame": int(self.slider.value), "label": self.ann_label.value,
                  "note": self.ann_note.value}
        if end >= 0:
            fields["frame_end"] = min(end, run.n_frames - 1)
        try:
            self.store.add(fields)
        except AnnotationError as exc:
            if client is not None:
                client.add_notification("Annotation not added", str(exc), color="red")
            return
        self.refresh_annotations()

    def goto_annotation(self, direction: int) -> None:
        run = self.scene.run
        if run is None:
            return
        frames = sorted({a.frame for a in self.store.list(run.id)})
        t = int(self.slider.value)
        options = [f for f in frames if (f > t if direction > 0 else f < t)]
        if options:
            self.slider.value = options[0] if direction > 0 else options[-1]


def _layer_label(name: str) -> str:
    return {"tracked": "Tracked body", "truth": "Ground truth", "camera": "Camera + video",
            "latent": "Latent islands", "particles": "Particles", "links": "Graph links",
            "trail": "Estimate trail"}[name]
