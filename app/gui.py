"""The viser GUI beside the scene: one time cursor (the frame slider) drives every view.

Panels: playback (slider with annotation marks, play/pause, step, speed, jump, go to frame),
run selector, layer toggles, the frame's numbers, the error-over-time plot of every loaded run
with a cursor, the coach's 2D overlay, annotations (add at the cursor, previous/next), and the
live step-through of the filter. Keys in the 3D page: ``,`` / ``.`` step one frame (with Shift
ten), Space plays and pauses (viser keeps W/A/S/D/Q/E and the arrows for the camera).
"""

from __future__ import annotations

import threading
import time

import numpy as np
import viser

from app.runs import Registry
from app.scene import LAYERS, SceneView
from app.stepper import LiveStepper
from app.store import AnnotationError, AnnotationStore
from gpdmgraph.errors import InputError

SPEEDS = ("0.25x", "0.5x", "1x", "2x")


class Gui:
    """The controls; built once, rebuilt in place when another run is selected."""

    def __init__(self, server: viser.ViserServer, scene: SceneView, registry: Registry,
                 store: AnnotationStore):
        self.server = server
        self.scene = scene
        self.registry = registry
        self.store = store
        self.playing = False
        self._stop = threading.Event()
        gui = server.gui
        gui.configure_theme(control_width="large", dark_mode=False)
        run_ids = registry.run_ids() or ["(no runs)"]
        self.run_select = gui.add_dropdown("Run", tuple(run_ids), initial_value=run_ids[0])
        with gui.add_folder("Playback"):
            self.slider = gui.add_slider("Frame", 0, 1, 1, 0)
            with gui.add_folder("Transport", expand_by_default=True):
                self.back = gui.add_button("◀ step", hint="previous frame (,)")
                self.play = gui.add_button("▶ play", hint="play / pause (Space)")
                self.forward = gui.add_button("step ▶", hint="next frame (.)")
                self.back10 = gui.add_button("◀◀ 10", hint="10 frames back (Shift+,)")
                self.forward10 = gui.add_button("10 ▶▶", hint="10 frames on (Shift+.)")
            self.speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1x")
            self.loop = gui.add_checkbox("Loop", True)
        with gui.add_folder("Frame numbers"):
            self.stats = gui.add_markdown("")
        with gui.add_folder("Error over time"):
            self.plot = None
            self._plot_folder = gui.add_folder("plot", expand_by_default=True)
        with gui.add_folder("2D view (coach)"):
            self.overlay = gui.add_image(np.zeros((240, 320, 3), np.uint8), label="video + bodies",
                                         format="jpeg")
        with gui.add_folder("Layers"):
            self.layers = {name: gui.add_checkbox(_layer_label(name), True) for name in LAYERS}
        with gui.add_folder("Annotations"):
            self.ann_label = gui.add_text("Label", "tracking lost")
            self.ann_note = gui.add_text("Note", "")
            self.ann_end = gui.add_number("Range end (frame, -1 = none)", -1, min=-1, step=1)
            self.ann_add = gui.add_button("Add at cursor")
            self.ann_prev = gui.add_button("◀ previous annotation")
            self.ann_next = gui.add_button("next annotation ▶")
            self.ann_list = gui.add_markdown("")
        with gui.add_folder("Step-through (live filter)"):
            self.live_start = gui.add_button("Start live filter")
            self.live_next = gui.add_button("Next stage ▶", disabled=True)
            self.live_status = gui.add_markdown("Runs the filter on this run's capture, one "
                                                "stage at a time.")
        self.stepper = LiveStepper(scene)
        self._wire()
        self._player = threading.Thread(target=self._play_loop, name="gpdmgraph-play",
                                        daemon=True)
        self._player.start()
        if registry.run_ids():
            self.select_run(run_ids[0])

    # -- wiring -----------------------------------------------------------------------------

    def _wire(self) -> None:
        self.slider.on_update(lambda _: self.scene.show_frame(int(self.slider.value)))
        self.back.on_click(lambda _: self.step(-1))
        self.forward.on_click(lambda _: self.step(1))
        self.back10.on_click(lambda _: self.step(-10))
        self.forward10.on_click(lambda _: self.step(10))
        self.play.on_click(lambda _: self.toggle_play())
        self.run_select.on_update(lambda _: self.select_run(self.run_select.value))
        for name, box in self.layers.items():
            box.on_update(lambda event, name=name: self.scene.set_layer(name, event.target.value))
        self.ann_add.on_click(lambda event: self.add_annotation(event.client))
        self.ann_prev.on_click(lambda _: self.goto_annotation(-1))
        self.ann_next.on_click(lambda _: self.goto_annotation(1))
        self.live_start.on_click(lambda event: self._live(event.client, start=True))
        self.live_next.on_click(lambda event: self._live(event.client, start=False))
        self.scene.on_frame(self._frame_changed)
        gui = self.server.gui
        keys = ((",", None, -1), (".", None, 1), (",", "shift", -10), (".", "shift", 10))
        for key, modifier, delta in keys:
            command = gui.add_command(f"step {delta:+d}", hotkey=key, modifier=modifier)
            command.on_trigger(lambda _, delta=delta: self.step(delta))
        gui.add_command("play / pause", hotkey="space").on_trigger(lambda _: self.toggle_play())

    def select_run(self, run_id: str) -> None:
        if run_id not in self.registry.run_ids():
            return
        run = self.scene.set_run(run_id)
        self.playing = False
        self.play.label = "▶ play"
        self.slider.max = max(run.n_frames - 1, 1)
        self.slider.value = 0
        self.layers["truth"].disabled = run.truth is None
        self.layers["camera"].disabled = run.bundle_path is None
        self.refresh_annotations()
        self._build_plot()
        self._frame_changed(self.scene.frame)

    # -- playback ---------------------------------------------------------------------------

    def step(self, delta: int) -> None:
        run = self.scene.run
        if run is None:
            return
        self.slider.value = int(min(max(self.slider.value + delta, 0), run.n_frames - 1))

    def toggle_play(self) -> None:
        self.playing = not self.playing
        self.play.label = "❚❚ pause" if self.playing else "▶ play"

    def _play_loop(self) -> None:
        while not self._stop.is_set():
            run = self.scene.run
            if not self.playing or run is None:
                time.sleep(0.05)
                continue
            fps = float(run.header.get("settings", {}).get("fps", 60.0) or 60.0)
            speed = float(self.speed.value.rstrip("x"))
            started = time.perf_counter()
            t = int(self.slider.value) + 1
            if t >= run.n_frames:
                if not self.loop.value:
                    self.toggle_play()
                    continue
                t = 0
            self.slider.value = t
            time.sleep(max(0.0, 1.0 / (fps * speed) - (time.perf_counter() - started)))

    def close(self) -> None:
        self._stop.set()

    # -- per frame --------------------------------------------------------------------------

    def _frame_changed(self, t: int) -> None:
        run = self.scene.run
        if run is None:
            return
        a = run.arrays
        error = "n/a (no truth)" if run.error_mm is None else f"{run.error_mm[t]:.1f} mm"
        counts = run.particles_per_space(t)
        jumps = a["jumps"][t]
        moved = int(jumps.sum() - np.trace(jumps))
        lines = [
            f"**frame** {t} / {run.n_frames - 1} (source frame {int(a['frame_numbers'][t])})",
            f"**error** {error}",
            f"**ESS** {a['ess'][t]:.1f} of {run.n_particles}",
            "**particles per space** " + ", ".join(f"{k}: {c}" for k, c in enumerate(counts)),
            f"**jumps this frame** {moved}",
        ]
        self.stats.content = "  \n".join(lines)
        if self.scene.overlay_image is not None:
            self.overlay.image = self.scene.overlay_image
        if self.plot is not None:
            self._move_cursor(t)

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
        if not curves:
            return
        length = max(len(c) for _, c in curves)
        x = np.arange(length, dtype=np.float64)
        ys = [np.pad(c.astype(np.float64), (0, length - len(c)), constant_values=np.nan)
              for _, c in curves]
        self._plot_x = x
        self._plot_ys = ys
        self._plot_current = next((i for i, (rid, _) in enumerate(curves)
                                   if rid == self.run_select.value), 0)
        palette = ("#e07820", "#2860c0", "#30a050", "#a030a0", "#c03030", "#606060")
        series = [{"label": "frame"}]
        series += [{"label": rid, "stroke": palette[i % len(palette)], "width": 1.5}
                   for i, (rid, _) in enumerate(curves)]
        series.append({"label": "cursor", "stroke": "#000000", "width": 0,
                       "points": {"show": True, "size": 9, "fill": "#000000"}})
        with self._plot_folder:
            self.plot = self.server.gui.add_uplot(
                data=(x, *ys, self._cursor(0)), series=tuple(series), title="error (mm)",
                aspect=1.6, legend={"show": True},
                scales={"x": {"time": False, "auto": True}})

    def _cursor(self, t: int) -> np.ndarray:
        cursor = np.full_like(self._plot_x, np.nan)
        if t < len(cursor):
            cursor[t] = self._plot_ys[self._plot_current][t]
        return cursor

    def _move_cursor(self, t: int) -> None:
        self.plot.data = (self._plot_x, *self._plot_ys, self._cursor(t))

    # -- step-through -----------------------------------------------------------------------

    def _live(self, client, start: bool) -> None:
        run = self.scene.run
        if run is None:
            return
        self.playing = False
        try:
            info = self.stepper.start(run) if start else self.stepper.next_stage()
        except (InputError, ImportError) as exc:
            self.live_status.content = f"**cannot step**: {exc}"
            return
        self.live_next.disabled = False
        self.live_status.content = (f"**live frame** {info['frame']}  \n**stage** "
                                    f"{info['stage']} ({info['ms']:.1f} ms)")

    # -- annotations ------------------------------------------------------------------------

    def refresh_annotations(self) -> None:
        run = self.scene.run
        if run is None:
            return
        items = self.store.list(run.id)
        self.slider.marks = tuple((a.frame, a.label) for a in items) or None
        self.ann_list.content = "  \n".join(
            f"{a.frame}{'' if a.frame_end is None else f'-{a.frame_end}'}: **{a.label}** "
            f"{a.note}" for a in items) or "(none)"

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
            "latent": "Latent islands", "particles": "Particles", "links": "Graph links"}[name]
