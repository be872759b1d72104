"""The Filter tab: the live step-through of the particle filter, the weight histogram of the
frame and the ESS over time."""

from __future__ import annotations

import numpy as np

from app.colors import weight_scale_legend
from app.panels import Context
from app.panels.latent import frame_numbers
from app.panels.playback import PlaybackPanel
from app.plots import (
    CURSOR_SERIES,
    cursor,
    fixed_scales,
    resampling_rule,
    weight_histogram,
)
from app.runs import RunData
from app.stepper import LiveStepper
from gpdmgraph.errors import InputError

INIT_CHOICES = ("truth at frame 0", "training frame", "picked pose")
RULE_LABEL = "resampling threshold (dashed)"
"""The ESS plot's legend entry of the resampling rule; the rule in words is written below."""
ESS_TOP = 1.1
"""The ESS plot's y range, over the particle count: room for the top tick's label (at 1.02 the
label "1,000" was cut in half by the plot's top edge)."""


class FilterPanel:
    """Step-through controls and the particle-filter plots."""

    def __init__(self, ctx: Context, playback: PlaybackPanel):
        self.ctx = ctx
        self.playback = playback
        gui = ctx.gui
        with gui.add_folder("Step-through (live filter)"):
            self.live_init = gui.add_dropdown("Start from", INIT_CHOICES,
                                              initial_value=INIT_CHOICES[0])
            self.live_frame = gui.add_slider("Training frame", 0, 1, 1, 0, visible=False)
            self.live_start = gui.add_button("Start live filter")
            self.live_next = gui.add_button("Next stage ▶", disabled=True)
            self.live_frame_btn = gui.add_button("Finish frame ▶▶", disabled=True)
            self.live_status = gui.add_markdown("Runs the filter on this run's capture, "
                                                "one stage at a time.")
        self.stats = gui.add_markdown("")
        self.weight_legend = gui.add_html(weight_scale_legend())
        self.hist = None
        self._hist_folder = gui.add_folder("Weights of this frame", expand_by_default=True)
        self.ess_plot = None
        self.ess_rule = None
        """The resampling rule in words, under the ESS plot (as the dashed line's legend entry
        it wrapped over four lines, between a lone marker and a lone ':')."""
        self._ess_folder = gui.add_folder("ESS over time", expand_by_default=True)
        self._ess_data: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._live_ess = np.zeros(0)
        self._training = None
        self.stepper = LiveStepper(ctx.scene)
        self.live_init.on_update(lambda _: self._live_init_changed())
        self.live_start.on_click(lambda event: self.live(event.client, "start"))
        self.live_next.on_click(lambda event: self.live(event.client, "stage"))
        self.live_frame_btn.on_click(lambda event: self.live(event.client, "frame"))

    def set_run(self, run: RunData) -> None:
        self.stepper.close()
        self._setup_live(run)
        self.live_next.disabled = True
        self.live_frame_btn.disabled = True
        self._build_plots(run)

    def on_frame(self, run: RunData, t: int) -> None:
        a = run.arrays
        head, ess, spaces, jumps = frame_numbers(run, t)
        top = float(a["particles_weight"][t].max())
        self.stats.content = "  \n".join([
            head, ess, f"**largest weight** {top:.3g} ({top * run.n_particles:.1f}× uniform)",
            spaces, jumps])
        if self.hist is not None:
            self.hist.data = weight_histogram(a["particles_weight"][t])
        if self.ess_plot is not None:
            x, ess_series, rule = self._ess_data
            self.ess_plot.data = (x, ess_series, rule, self._live_ess, cursor(ess_series, t))

    def close(self) -> None:
        self.stepper.close()

    def _build_plots(self, run: RunData) -> None:
        """The weight histogram (log10 of P times the weight; 0 = uniform) and the ESS over
        time with the resampling rule the run used drawn as its threshold line."""
        for name in ("hist", "ess_plot", "ess_rule"):
            if getattr(self, name) is not None:
                getattr(self, name).remove()
                setattr(self, name, None)
        gui = self.ctx.gui
        p = run.n_particles
        ess = run.arrays["ess"].astype(np.float64)
        x = np.arange(run.n_frames, dtype=np.float64)
        threshold, rule = resampling_rule(run.header.get("settings") or {}, p)
        self._ess_data = (x, ess, np.full(run.n_frames, threshold))
        self._live_ess = np.full(run.n_frames, np.nan)
        hist_x, _ = weight_histogram(run.arrays["particles_weight"][0])
        most = max(float(weight_histogram(w)[1].max()) for w in run.arrays["particles_weight"])
        with self._hist_folder:
            self.hist = gui.add_uplot(
                data=weight_histogram(run.arrays["particles_weight"][0]),
                series=({"label": "log10(P·w)"},
                        {"label": "particles", "stroke": "#2860c0", "width": 1.5,
                         "fill": "rgba(40, 96, 192, 0.3)"}),
                title="weight histogram (0 = uniform 1/P)", aspect=2.0,
                legend={"show": False},
                scales=fixed_scales((hist_x[0], hist_x[-1]), (0, max(most, 1.0) * 1.05)))
        with self._ess_folder:
            self.ess_plot = gui.add_uplot(
                data=(x, ess, self._ess_data[2], self._live_ess, cursor(ess, 0)),
                series=({"label": "frame"},
                        {"label": "ESS (before resampling)", "stroke": "#2860c0", "width": 1.5},
                        {"label": RULE_LABEL, "stroke": "#c03030", "width": 1.5,
                         "dash": [6, 4]},
                        {"label": "live filter", "stroke": "#e07820", "width": 2,
                         "points": {"show": True, "size": 5, "fill": "#e07820"}},
                        CURSOR_SERIES),
                title=f"ESS of {p} particles", aspect=2.0, legend={"show": True},
                scales=fixed_scales((0, max(run.n_frames - 1, 1)), (0, p * ESS_TOP)))
            self.ess_rule = gui.add_markdown(f"*{RULE_LABEL}*: {rule}")

    # -- step-through -----------------------------------------------------------------------

    def _setup_live(self, run: RunData) -> None:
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
        scene = self.ctx.scene
        run = scene.run
        if run is None:
            return None
        self.playback.pause()
        slider = self.playback.slider
        # the time cursor goes to the frame the live filter works on (before it draws)
        if action == "start":
            slider.value = 0
        elif self.stepper.filter is not None and not self.stepper.filter.done:
            slider.value = min(self.stepper.filter.frame, run.n_frames - 1)
        try:
            if action == "start":
                choice = self.live_init.value
                if choice == "truth at frame 0":
                    info = self.stepper.start(run)
                elif choice == "training frame":
                    info = self.stepper.start(run, training_frame=int(self.live_frame.value))
                else:
                    picked = scene.picked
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
        self.show_live(run, info)
        return info

    def show_live(self, run: RunData, info: dict) -> None:
        """Every number and plot of the tab from the live filter after a stage: what the
        stage did, the particles per space, the weight histogram and the live ESS."""
        state = info["state"]
        self.live_status.content = (
            f"**live frame {info['frame']}, stage {info['stage']}** ({info['ms']:.1f} ms)  \n"
            f"**started from** {info['start']}  \n"
            f"**speed scale** {info['speed']:.2f} ± {info['speed_spread']:.2f}\n\n"
            + "\n".join(f"- {line}" for line in info["explain"].lines))
        counts = np.bincount(np.asarray(state.space, dtype=np.intp), minlength=run.n_spaces)
        top = float(np.max(state.weights))
        p = len(state.weights)
        self.stats.content = "  \n".join([
            f"**live filter**, frame {info['frame']} after {info['stage']}",
            f"**ESS** {info['ess']:.1f} of {p}",
            f"**largest weight** {top:.3g} ({top * p:.1f}× uniform)",
            "**particles per space** " + ", ".join(f"{k}: {c}" for k, c in enumerate(counts))])
        if self.hist is not None:
            self.hist.data = weight_histogram(state.weights)
        # the live ESS is the likelihood's, seen after that stage or after a whole frame
        whole = info["explain"].stage == "frame"
        if self.ess_plot is not None and (info["stage"] == "likelihood" or whole):
            x, ess_series, rule = self._ess_data
            if info["frame"] < len(self._live_ess):
                self._live_ess[info["frame"]] = info["explain"].numbers["ess"] if whole \
                    else info["ess"]
            self.ess_plot.data = (x, ess_series, rule, self._live_ess,
                                  cursor(self._live_ess, info["frame"]))
