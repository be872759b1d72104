"""The time cursor: frame slider (with annotation marks), play/pause, step, jump by N, go to a
frame, speed presets and a loop range; ``,`` / ``.`` step one frame (Shift ten), Space plays.

The slider is the one cursor every view follows: its value is read and acted on under one
re-entrant lock, because viser runs a client's callbacks on a thread pool (two hotkeys pressed
quickly would otherwise both read the same frame, and a callback that read an older value during
a drag could show it after a newer one), and setting the slider from the server runs its
callback at once.
"""

from __future__ import annotations

import threading
import time

from viser._messages import GuiSliderMark

from app.panels import Context
from app.runs import RunData

SLIDER_PX = 190.0
"""Width of the frame slider's track in the control panel (viser's "large" panel: 193 px)."""
RANGE_END = "◂"
"""The mark at a range's end (it is not an annotation of its own)."""
MARK_CHARS = 16
"""Longest mark label; a longer one ends in "…" (the Notes tab lists them whole)."""
_NARROW, _WIDE = set("fijlrtI.,:;!|'()[]- "), set("mwMW")


def label_px(label: str) -> float:
    """The width of a mark label in pixels, about (the slider's 8.9 px sans-serif, measured in
    Chromium: i 2.0, a 4.9, m 7.4, A 5.9, digits 4.9; a little over, so what fits fits)."""
    return sum(2.5 if c in _NARROW else 7.5 if c in _WIDE else 6.2 if c.isupper()
               else 4.9 if c.isascii() else 9.0 for c in label)


def legible_marks(marks: tuple[tuple[int, str], ...], last: int, width_px: float = SLIDER_PX,
                  gap_px: float = 1.5) -> list[tuple[int, str]]:
    """The marks as they fit under a slider ``width_px`` wide over frames 0..``last``: marks
    whose labels would overlap become one at the first one's frame saying how many
    annotations it holds ("3 notes"; a range's end mark counts none), a long label is cut
    short, and the first and last frame are labelled where no mark covers them. Each label
    is centred on its frame, as the slider draws it."""
    def x(frame: int) -> float:
        return width_px * frame / max(last, 1)

    def text(group: list[tuple[int, str]]) -> str:
        notes = [label for _, label in group if label != RANGE_END]
        if len(notes) > 1:
            return f"{len(notes)} notes"
        label = notes[0] if notes else RANGE_END
        return label if len(label) <= MARK_CHARS else label[:MARK_CHARS - 1].rstrip() + "…"

    def right(group: list[tuple[int, str]]) -> float:
        return x(group[0][0]) + label_px(text(group)) / 2

    groups: list[list[tuple[int, str]]] = []
    for mark in sorted(marks, key=lambda m: m[0]):
        label = text([mark])
        if groups and x(mark[0]) - label_px(label) / 2 < right(groups[-1]) + gap_px:
            groups[-1].append(mark)
        else:
            groups.append([mark])
    shown = [(group[0][0], text(group)) for group in groups]
    boxes = [(x(f) - label_px(t) / 2 - gap_px, x(f) + label_px(t) / 2 + gap_px) for f, t in shown]
    for frame in sorted({0, last}):
        half = label_px(str(frame)) / 2
        if all(x(frame) + half <= low or x(frame) - half >= high for low, high in boxes):
            shown.append((frame, str(frame)))
    return sorted(shown)


SPEEDS = ("0.25x", "0.5x", "1x", "2x")
STEPS = ("◀ N", "◀ 1", "1 ▶", "N ▶")


class PlaybackPanel:
    """The playback folder and the frame hotkeys of one tab."""

    def __init__(self, ctx: Context):
        self.ctx = ctx
        self.playing = False
        self.marks: tuple[tuple[int, str], ...] = ()
        """The annotation marks shown under the slider."""
        self.lock = threading.RLock()
        gui = ctx.gui
        with gui.add_folder("Playback"):
            self.slider = gui.add_slider("Frame", 0, 1, 1, 0)
            self.play = gui.add_button("▶ play", hint="play / pause (Space)")
            self.transport = gui.add_button_group("Step", STEPS,
                                                  hint="one frame (, and .) or N frames "
                                                       "(Shift+, and Shift+.)")
            self.jump = gui.add_number("N (jump)", 10, min=1, step=1)
            self.goto = gui.add_number("Go to frame", 0, min=0, step=1)
            self.speed = gui.add_button_group("Speed", SPEEDS)
            self.speed.value = "1x"
            self.loop = gui.add_checkbox("Loop", True)
            self.loop_range = gui.add_multi_slider("Loop range", 0, 1, 1, (0, 1), min_range=0)
        self.slider.on_update(lambda _: self._show_slider_frame())
        self.play.on_click(lambda _: self.toggle_play())
        self.transport.on_click(lambda event: self.transport_step(event.target.value))
        self.goto.on_update(lambda _: self.go_to(int(self.goto.value)))
        keys = ((",", None, -1), (".", None, 1), (",", "shift", -10), (".", "shift", 10))
        for key, modifier, delta in keys:
            command = gui.add_command(f"step {delta:+d}", hotkey=key, modifier=modifier)
            command.on_trigger(lambda _, delta=delta: self.step(delta))
        gui.add_command("play / pause", hotkey="space").on_trigger(lambda _: self.toggle_play())
        self._player = threading.Thread(target=self._play_loop, name="gpdmgraph-play",
                                        daemon=True)
        self._player.start()

    def set_run(self, run: RunData) -> None:
        """Stop playing and span the slider, go-to and loop range over the run's frames."""
        self.pause()
        last = max(run.n_frames - 1, 1)
        self.slider.max = last
        self.slider.value = 0
        self.goto.max = run.n_frames - 1
        self.loop_range.max = last
        self.loop_range.value = (0, last)

    def set_marks(self, marks: tuple[tuple[int, str], ...]) -> None:
        """Marks (frame, label) under the frame slider, beside its first and last frame,
        merged where their labels would overlap (:func:`legible_marks`: marks a few frames
        apart were drawn on top of each other). viser 1.1.1 keeps a slider's marks in the
        private ``_marks`` prop (a public ``marks`` attribute would stay on the server), as
        ``GuiSliderMark`` values."""
        self.marks = tuple(marks)
        self.slider._marks = tuple(GuiSliderMark(value=float(frame), label=label)
                                   for frame, label in legible_marks(marks,
                                                                     int(self.slider.max)))

    @property
    def frame(self) -> int:
        return int(self.slider.value)

    def _show_slider_frame(self) -> None:
        """Show the slider's frame, read under the lock, so the last callback to run shows the
        slider's latest value."""
        with self.lock:
            t = int(self.slider.value)
            self.ctx.scene.show_frame(t)
            # "Go to frame" shows the cursor's frame: it said 0 after a scrub to 40, and typing
            # 0 there then changed nothing (viser sends no update for an unchanged value)
            self.goto.value = t

    def step(self, delta: int) -> None:
        run = self.ctx.scene.run
        if run is None:
            return
        with self.lock:
            self.slider.value = int(min(max(self.slider.value + delta, 0), run.n_frames - 1))

    def go_to(self, t: int) -> None:
        run = self.ctx.scene.run
        if run is not None:
            self.slider.value = int(min(max(t, 0), run.n_frames - 1))

    def transport_step(self, value: str) -> None:
        n = max(int(self.jump.value), 1)
        self.step({"◀ N": -n, "◀ 1": -1, "1 ▶": 1, "N ▶": n}[value])

    def toggle_play(self) -> None:
        self.playing = not self.playing
        self.play.label = "❚❚ pause" if self.playing else "▶ play"

    def pause(self) -> None:
        self.playing = False
        self.play.label = "▶ play"

    def next_play_frame(self, t: int) -> int | None:
        """The frame after t while playing: within the loop range when looping (wrapping to
        its start), else the next frame; None at the end without looping."""
        run = self.ctx.scene.run
        lo, hi = (int(v) for v in self.loop_range.value)
        hi = min(hi, run.n_frames - 1)
        if self.loop.value:
            return lo if t >= hi or t < lo else t + 1
        return t + 1 if t + 1 < run.n_frames else None

    def _play_loop(self) -> None:
        while not self.ctx.stop.is_set():
            run = self.ctx.scene.run
            if not self.playing or run is None:
                time.sleep(0.05)
                continue
            fps = float(run.header.get("settings", {}).get("fps", 60.0) or 60.0)
            speed = float(str(self.speed.value).rstrip("x"))
            started = time.perf_counter()
            with self.lock:
                t = self.next_play_frame(int(self.slider.value))
                if t is not None:
                    self.slider.value = t
            if t is None:
                self.toggle_play()
                continue
            time.sleep(max(0.0, 1.0 / (fps * speed) - (time.perf_counter() - started)))
