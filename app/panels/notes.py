"""The Notes tab: annotations of the run (add at the cursor, a range, previous/next), drawn as
marks under the frame slider (a range as a mark at each end), and kept up to date while the tab
is open: annotations made elsewhere (the REST API, another tab) appear within
:data:`~app.gui.WATCH_EVERY_S`."""

from __future__ import annotations

from app.panels import Context
from app.panels.playback import RANGE_END, PlaybackPanel
from app.runs import RunData
from app.store import AnnotationError


def timeline_marks(items) -> tuple[tuple[int, str], ...]:
    """Slider marks of annotations: (frame, label) for a frame; for a range, the label at its
    start (with "▸") and a "◂" at its end. Sorted by frame."""
    marks = []
    for a in items:
        if a.frame_end is not None and a.frame_end > a.frame:
            marks += [(int(a.frame), f"{a.label} ▸"), (int(a.frame_end), RANGE_END)]
        else:
            marks.append((int(a.frame), a.label))
    return tuple(sorted(marks, key=lambda m: m[0]))


def annotation_key(items) -> tuple:
    """What the panel shows of the annotations (to tell when they changed)."""
    return tuple((a.id, a.frame, a.frame_end, a.label, a.note) for a in items)


class NotesPanel:
    """Annotations of the selected run."""

    def __init__(self, ctx: Context, playback: PlaybackPanel):
        self.ctx = ctx
        self.playback = playback
        gui = ctx.gui
        self.label = gui.add_text("Label", "tracking lost")
        self.note = gui.add_text("Note", "")
        self.end = gui.add_number("Range end (frame, -1 = none)", -1, min=-1, step=1)
        self.add = gui.add_button("Add at cursor")
        self.prev = gui.add_button("◀ previous annotation")
        self.next = gui.add_button("next annotation ▶")
        self.list = gui.add_markdown("")
        self._shown: tuple | None = None
        self.add.on_click(lambda event: self.add_annotation(event.client))
        self.prev.on_click(lambda _: self.goto_annotation(-1))
        self.next.on_click(lambda _: self.goto_annotation(1))

    def set_run(self, run: RunData) -> None:
        self.refresh()

    def refresh(self) -> None:
        run = self.ctx.scene.run
        if run is None:
            return
        items = self.ctx.store.list(run.id)
        self._shown = annotation_key(items)
        self.playback.set_marks(timeline_marks(items))
        lines = [f"- frame {a.frame}" + (f"–{a.frame_end}" if a.frame_end is not None else "")
                 + f": **{a.label}** {a.note}" for a in items]
        self.list.content = "\n".join(lines) or "no annotations yet"

    def refresh_if_changed(self) -> bool:
        """Redraw when the store's annotations of the run differ from those shown."""
        run = self.ctx.scene.run
        if run is None or annotation_key(self.ctx.store.list(run.id)) == self._shown:
            return False
        self.refresh()
        return True

    def add_annotation(self, client) -> None:
        run = self.ctx.scene.run
        if run is None:
            return
        end = int(self.end.value)
        frame = self.playback.frame
        fields = {"run": run.id, "frame": frame, "label": self.label.value,
                  "note": self.note.value}
        if end >= 0:
            fields["frame_end"] = min(end, run.n_frames - 1)
        try:
            if 0 <= end < frame:  # said in this tab's words, not the store's field names
                raise AnnotationError(f"Range end {end} is before the cursor's frame {frame}: "
                                      "a range starts at the cursor (Range end -1: no range)")
            self.ctx.store.add(fields)
        except AnnotationError as exc:
            if client is not None:
                client.add_notification("Annotation not added", str(exc), color="red")
            return
        self.refresh()

    def goto_annotation(self, direction: int) -> None:
        run = self.ctx.scene.run
        if run is None:
            return
        frames = sorted({a.frame for a in self.ctx.store.list(run.id)})
        t = self.playback.frame
        options = [f for f in frames if (f > t if direction > 0 else f < t)]
        if options:
            self.playback.slider.value = options[0] if direction > 0 else options[-1]
