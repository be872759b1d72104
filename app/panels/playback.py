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
        """Marks (frame, label) under the frame slider, beside its first and last frame.
        viser 1.1.1 keeps a slider's marks in the private ``_marks`` prop (a public ``marks``
        attribute would stay on the server), as ``GuiSliderMark`` values."""
        last = int(self.slider.max)
        ends = [(0, "0"), (last, str(last))]
        taken = {frame for frame, _ in marks}
        everything = sorted([*marks, *(m for m in ends if m[0] not in taken)])
        self.marks = tuple(marks)
        self.slider._marks = tuple(GuiSliderMark(value=float(frame), label=label)
                                   for frame, label in everything)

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
