"""The Coach tab: joint angles (tracked and true), the 2D overlay, the error over time and the
overlay video export with progress."""

from __future__ import annotations

import threading
import time

import numpy as np

from app.angles import angles_table, joint_angles
from app.colors import COMPARE_RGB, TRACKED_RGB, TRUTH_RGB, hex_color, swatch_legend
from app.panels import Context, run_javascript
from app.plots import CURSOR_SERIES, cursor, fixed_scales, nice_top, time_range
from app.recording import record_run, recording_path
from app.runs import RunData
from gpdmgraph.errors import InputError

FULLSCREEN_JS = {True: "if (!document.fullscreenElement) document.documentElement"
                       ".requestFullscreen().catch(() => {});",
                 False: "if (document.fullscreenElement) document.exitFullscreen();"}


def error_curves(run: RunData, compared: list[RunData]) -> list[tuple[str, np.ndarray]]:
    """(label, error (T,) mm) of the run and of each compared run with truth, on the run's
    frames (NaN where a run has no frame)."""
    out = []
    for r in [run, *compared]:
        if r.error_mm is None:
            continue
        y = np.full(run.n_frames, np.nan)
        n = min(run.n_frames, len(r.error_mm))
        y[:n] = r.error_mm[:n]
        out.append((f"{r.id} ({r.header.get('method')})", y))
    return out


class CoachPanel:
    """What a coach reads off the tracked motion."""

    def __init__(self, ctx: Context):
        self.ctx = ctx
        gui = ctx.gui
        self.full = gui.add_button("Video full window", hint="the video with the bodies "
                                   "over it, filling the window (press again to go back)")
        self.legend = gui.add_html("")
        self.overlay = gui.add_image(np.zeros((240, 320, 3), np.uint8),
                                     label="video + bodies", format="jpeg")
        self.error_now = gui.add_markdown("")
        self.plot = None
        self.diff_plot = None
        self._plot_folder = gui.add_folder("Error over time", expand_by_default=True)
        self.angles = gui.add_markdown("")
        with gui.add_folder("Export"):
            self.export = gui.add_button("Make overlay MP4")
            self.export_bar = gui.add_progress_bar(0.0, visible=False)
            self.export_status = gui.add_markdown("")
            self.record = gui.add_button("Save offline recording (HTML)",
                                         hint="the 3D scene over time, with the compared "
                                              "runs, as one page that opens without the server")
            self.record_bar = gui.add_progress_bar(0.0, visible=False)
            self.record_status = gui.add_markdown("")
        self._angles: tuple[np.ndarray, np.ndarray | None] | None = None
        self._x = np.zeros(0)
        self._curves: list[tuple[str, np.ndarray]] = []
        self._diffs: list[np.ndarray] = []
        self.export.on_click(lambda event: self._export(event.client))
        self.record.on_click(lambda _: self.start_recording())
        self.full.on_click(lambda event: self.toggle_full_window(event.client))

    def set_run(self, run: RunData) -> None:
        estimate = joint_angles(run.arrays["estimate_markers"])
        self._angles = (estimate, None if run.truth is None else joint_angles(run.truth))
        compared = self.ctx.scene.compared
        entries = [("truth (filled)", TRUTH_RGB, "fill"), ("tracked, this run", TRACKED_RGB,
                                                          "outline")]
        entries += [(f"{other.id}", rgb, "outline")
                    for other, rgb in zip(compared, COMPARE_RGB, strict=False)]
        self.legend.content = swatch_legend(entries)
        self._build_plots(run, compared)

    def on_frame(self, run: RunData, t: int) -> None:
        estimate, truth = self._angles
        self.angles.content = (f"**joint angles, frame {t}** (degrees)\n\n"
                               + angles_table(estimate[t], None if truth is None else truth[t]))
        if self.ctx.scene.overlay_image is not None:
            self.overlay.image = self.ctx.scene.overlay_image
        if self._curves:
            lines = [f"**error at frame {t}**"]
            base = self._curves[0][1][t]
            for i, (label, y) in enumerate(self._curves):
                delta = "" if i == 0 else f" ({y[t] - base:+.1f} mm vs this run)"
                lines.append(f"{label}: {y[t]:.1f} mm{delta}")
            self.error_now.content = "  \n".join(lines)
        else:
            self.error_now.content = "no error over time: the capture has no truth"
        if self.plot is not None:
            self.plot.data = (self._x, *(y for _, y in self._curves),
                              cursor(self._curves[0][1], t))
        if self.diff_plot is not None:
            self.diff_plot.data = (self._x, *self._diffs, cursor(self._diffs[0], t))

    def toggle_full_window(self, client=None) -> bool:
        """Switch the coach's full-window video on or off; returns whether it is on."""
        scene = self.ctx.scene
        on = not scene.full_window
        scene.set_full_window(on)
        self.full.label = "Leave full window" if on else "Video full window"
        if client is not None:
            # the browser's own full screen, while the click still counts as a user gesture
            run_javascript(client, FULLSCREEN_JS[on])
        return on

    def _build_plots(self, run: RunData, compared: list[RunData]) -> None:
        """Error over time of the run and the compared runs, with a cursor point, and each
        compared run's difference to this one."""
        for name in ("plot", "diff_plot"):
            if getattr(self, name) is not None:
                getattr(self, name).remove()
                setattr(self, name, None)
        self._curves = error_curves(run, compared)
        if not self._curves or run.error_mm is None:
            self._curves = []
            return
        self._x = np.arange(run.n_frames, dtype=np.float64)
        colors = [hex_color(TRACKED_RGB)] + [hex_color(c) for c in COMPARE_RGB]
        series = [{"label": "frame"}]
        series += [{"label": label, "stroke": colors[i % len(colors)], "width": 2}
                   for i, (label, _) in enumerate(self._curves)]
        series.append(CURSOR_SERIES)
        top = nice_top(np.concatenate([y for _, y in self._curves]))
        gui = self.ctx.gui
        with self._plot_folder:
            self.plot = gui.add_uplot(
                data=(self._x, *(y for _, y in self._curves), cursor(self._curves[0][1], 0)),
                series=tuple(series), title="15-marker error (mm)", aspect=1.6,
                legend={"show": True}, scales=fixed_scales(time_range(run.n_frames), (0, top)))
            base = self._curves[0][1]
            self._diffs = [y - base for _, y in self._curves[1:]]
            if self._diffs:
                span = nice_top(np.abs(np.concatenate(self._diffs)))
                diff_series = [{"label": "frame"}]
                diff_series += [{"label": f"{label} − this run",
                                 "stroke": colors[(i + 1) % len(colors)], "width": 2}
                                for i, (label, _) in enumerate(self._curves[1:])]
                diff_series.append(CURSOR_SERIES)
                self.diff_plot = gui.add_uplot(
                    data=(self._x, *self._diffs, cursor(self._diffs[0], 0)),
                    series=tuple(diff_series), title="difference per frame (mm, > 0: worse)",
                    aspect=2.0, legend={"show": True},
                    scales=fixed_scales(time_range(run.n_frames), (-span, span)))

    # -- export -----------------------------------------------------------------------------

    def _export(self, client) -> None:
        run = self.ctx.scene.run
        if run is None or self.ctx.start_export is None:
            return
        try:
            job_id = self.ctx.start_export(run.id)
        except InputError as exc:
            self.export_status.content = f"**cannot export**: {exc}"
            return
        self.export.disabled = True
        self.export_bar.visible = True
        threading.Thread(target=self._watch_export, args=(job_id, run.id), daemon=True,
                         name="gpdmgraph-export-watch").start()

    def start_recording(self) -> threading.Thread | None:
        """Write the run's offline recording in the background (progress below the button)."""
        run = self.ctx.scene.run
        if run is None:
            return None
        compare = [other.id for other in self.ctx.scene.compared]
        self.record.disabled = True
        self.record_bar.visible = True
        worker = threading.Thread(target=self._record, args=(run, compare), daemon=True,
                                  name="gpdmgraph-recording")
        worker.start()
        return worker

    def _record(self, run: RunData, compare: list[str]) -> None:
        out = recording_path(self.ctx.registry.data_dir, run.id)

        def progress(done: int, total: int) -> None:
            self.record_bar.value = 100.0 * done / total
            self.record_status.content = f"recording frame {done}/{total}"

        try:
            record_run(self.ctx.registry, run, out, compare=compare, progress=progress)
        except Exception as exc:  # shown in one line: the tab stays usable
            self.record_status.content = f"**recording failed**: {exc}"
        else:
            url = f"{self.ctx.api_url.rstrip('/')}/api/runs/{run.id}/export/recording.html"
            size = out.stat().st_size / 1e6
            self.record_status.content = (f"[download the recording]({url}) ({size:.1f} MB; "
                                          "opens in a browser, offline)")
        finally:
            self.record.disabled = False
            self.record_bar.visible = False

    def _watch_export(self, job_id: str, run_id: str) -> None:
        while not self.ctx.stop.is_set():
            job = self.ctx.jobs.snapshot(job_id)  # whole: never a state without its result
            self.export_bar.value = 100.0 * job["progress"]
            self.export_status.content = job["message"]
            if job["state"] not in ("queued", "running"):
                break
            time.sleep(0.2)
        self.export.disabled = False
        self.export_bar.visible = False
        if job["state"] == "done":
            self.export_status.content = f"[download the overlay MP4]({job['result']['url']})"
        else:
            self.export_status.content = f"**export {job['state']}**: {job['error']}"
