"""The Coach tab: joint angles (tracked and true), the 2D overlay, the error over time and the
overlay video export with progress."""

from __future__ import annotations

import threading
import time

import numpy as np

from app.angles import angles_table, joint_angles
from app.panels import Context
from app.plots import CURSOR_SERIES, NUMERIC_X, PALETTE, cursor
from app.runs import RunData
from gpdmgraph.errors import InputError


class CoachPanel:
    """What a coach reads off the tracked motion."""

    def __init__(self, ctx: Context):
        self.ctx = ctx
        gui = ctx.gui
        self.angles = gui.add_markdown("")
        self.overlay = gui.add_image(np.zeros((240, 320, 3), np.uint8),
                                     label="video + bodies", format="jpeg")
        self.plot = None
        self._plot_folder = gui.add_folder("Error over time", expand_by_default=True)
        with gui.add_folder("Export"):
            self.export = gui.add_button("Make overlay MP4")
            self.export_bar = gui.add_progress_bar(0.0, visible=False)
            self.export_status = gui.add_markdown("")
        self._angles: tuple[np.ndarray, np.ndarray | None] | None = None
        self._plot_x = np.zeros(0)
        self._plot_ys: list[np.ndarray] = []
        self._plot_current = 0
        self.export.on_click(lambda event: self._export(event.client))

    def set_run(self, run: RunData) -> None:
        estimate = joint_angles(run.arrays["estimate_markers"])
        self._angles = (estimate, None if run.truth is None else joint_angles(run.truth))
        self._build_plot(run.id)

    def on_frame(self, run: RunData, t: int) -> None:
        estimate, truth = self._angles
        self.angles.content = (f"**joint angles, frame {t}** (degrees)\n\n"
                               + angles_table(estimate[t], None if truth is None else truth[t]))
        if self.ctx.scene.overlay_image is not None:
            self.overlay.image = self.ctx.scene.overlay_image
        if self.plot is not None:
            current = self._plot_ys[min(self._plot_current, len(self._plot_ys) - 1)]
            self.plot.data = (self._plot_x, *self._plot_ys, cursor(current, t))

    def _build_plot(self, run_id: str) -> None:
        """Error over time of every run (NaN-padded to the longest), with a cursor point."""
        registry = self.ctx.registry
        curves = []
        for other in registry.run_ids():
            try:
                run = registry.run(other)
            except Exception:  # an unreadable run is listed with its error on the run page
                continue
            if run.error_mm is not None:
                curves.append((other, run.error_mm))
        if self.plot is not None:
            self.plot.remove()
            self.plot = None
        self._plot_current = next((i for i, (rid, _) in enumerate(curves) if rid == run_id), 0)
        if not curves:
            return
        length = max(len(c) for _, c in curves)
        x = np.arange(length, dtype=np.float64)
        ys = [np.pad(c.astype(np.float64), (0, length - len(c)), constant_values=np.nan)
              for _, c in curves]
        self._plot_x = x
        self._plot_ys = ys
        series = [{"label": "frame"}]
        series += [{"label": rid, "stroke": PALETTE[i % len(PALETTE)], "width": 1.5}
                   for i, (rid, _) in enumerate(curves)]
        series.append(CURSOR_SERIES)
        with self._plot_folder:
            self.plot = self.ctx.gui.add_uplot(
                data=(x, *ys, cursor(ys[self._plot_current], 0)), series=tuple(series),
                title="error (mm)", aspect=1.6, legend={"show": True}, scales=NUMERIC_X)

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

    def _watch_export(self, job_id: str, run_id: str) -> None:
        while not self.ctx.stop.is_set():
            job = self.ctx.jobs.get(job_id)
            self.export_bar.value = 100.0 * job.progress
            self.export_status.content = job.message
            if job.state not in ("queued", "running"):
                break
            time.sleep(0.2)
        self.export.disabled = False
        self.export_bar.visible = False
        if job.state == "done":
            self.export_status.content = f"[download the overlay MP4]({job.result['url']})"
        else:
            self.export_status.content = f"**export {job.state}**: {job.error}"
