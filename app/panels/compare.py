"""Comparing runs on one cursor: pick other runs of the same capture to show beside the
selected one (their bodies in the scene in their own colours, their latent islands, their error
curves and the per-frame difference in the Coach tab)."""

from __future__ import annotations

from collections.abc import Callable

from app.colors import COMPARE_RGB
from app.panels import Context
from app.runs import Registry, RunData


def same_capture(registry: Registry, run: RunData) -> list[str]:
    """Ids of the other readable runs of the capture ``run`` tracked (the same bundle folder,
    or the same bundle name when neither folder is on disk, and as many frames)."""
    out = []
    for run_id in registry.run_ids():
        if run_id == run.id:
            continue
        try:
            other = registry.run(run_id)
        except Exception:  # an unreadable run is listed with its error on the run page
            continue
        if run.bundle_path is not None or other.bundle_path is not None:
            same = run.bundle_path == other.bundle_path
        else:
            same = run.header.get("bundle") == other.header.get("bundle")
        if same and other.n_frames == run.n_frames:
            out.append(run_id)
    return out


class ComparePanel:
    """A checkbox per other run of the same capture; ``on_change(run ids)`` when they change."""

    def __init__(self, ctx: Context, on_change: Callable[[list[str]], None]):
        self.ctx = ctx
        self.on_change = on_change
        self.folder = ctx.gui.add_folder("Compare runs", expand_by_default=False)
        self.boxes: dict[str, object] = {}
        self._quiet = False
        with self.folder:
            self.info = ctx.gui.add_markdown("")

    def set_run(self, run: RunData) -> None:
        for box in self.boxes.values():
            box.remove()
        self.boxes = {}
        others = same_capture(self.ctx.registry, run)
        with self.folder:
            for run_id in others[:len(COMPARE_RGB)]:
                other = self.ctx.registry.run(run_id)
                box = self.ctx.gui.add_checkbox(f"{run_id} ({other.header.get('method')})",
                                                False)
                box.on_update(lambda _: self._changed())
                self.boxes[run_id] = box
        self.info.content = ("Other runs of this capture, shown on the same cursor."
                             if others else "No other run of this capture to compare with.")

    def _changed(self) -> None:
        if not self._quiet:
            self.on_change(self.selected())

    def selected(self) -> list[str]:
        return [run_id for run_id, box in self.boxes.items() if box.value]

    def select(self, run_ids: list[str]) -> None:
        """Tick exactly these runs (a link's ``compare=``) and show them."""
        self._quiet = True
        try:
            for run_id, box in self.boxes.items():
                box.value = run_id in run_ids
        finally:
            self._quiet = False
        self.on_change(self.selected())
