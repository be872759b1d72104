"""The Latent tab: the frame's numbers, the layers, the pose of a clicked latent point."""

from __future__ import annotations

import numpy as np

from app.panels import Context
from app.picking import Pick
from app.runs import RunData
from app.scene import LAYERS

LAYER_LABELS = {"tracked": "Tracked body", "truth": "Ground truth", "camera": "Camera + video",
                "latent": "Latent islands", "particles": "Particles", "links": "Graph links",
                "trail": "Estimate trail"}


def frame_numbers(run: RunData, t: int) -> tuple[str, str, str, str]:
    """Markdown lines of frame t: its place, the ESS, the particles per space and the jumps."""
    a = run.arrays
    counts = run.particles_per_space(t)
    jumps = a["jumps"][t]
    moved = int(jumps.sum() - np.trace(jumps))
    head = f"**frame** {t} / {run.n_frames - 1} (source frame {int(a['frame_numbers'][t])})"
    ess = f"**ESS** {a['ess'][t]:.1f} of {run.n_particles}"
    spaces = "**particles per space** " + ", ".join(f"{k}: {c}" for k, c in enumerate(counts))
    return head, ess, spaces, f"**jumps this frame** {moved}"


class LatentPanel:
    """Numbers, layer toggles and the picked pose."""

    def __init__(self, ctx: Context):
        self.ctx = ctx
        gui = ctx.gui
        self.stats = gui.add_markdown("")
        self.pick_info = gui.add_markdown("Click a latent island to see the pose of the "
                                          "learned point or particle nearest the click.")
        self.pick_clear = gui.add_button("Clear picked pose", disabled=True)
        with gui.add_folder("Layers"):
            self.layers = {name: gui.add_checkbox(LAYER_LABELS[name], True) for name in LAYERS}
        for name, box in self.layers.items():
            box.on_update(lambda event, name=name: ctx.scene.set_layer(name, event.target.value))
        self.pick_clear.on_click(lambda _: ctx.scene.clear_pick())
        ctx.scene.on_pick(self._picked)

    def set_run(self, run: RunData) -> None:
        self.layers["truth"].disabled = run.truth is None
        self.layers["camera"].disabled = run.bundle_path is None

    def on_frame(self, run: RunData, t: int) -> None:
        head, ess, spaces, jumps = frame_numbers(run, t)
        error = "n/a (no truth)" if run.error_mm is None else f"{run.error_mm[t]:.1f} mm"
        self.stats.content = "  \n".join([head, f"**error** {error}", ess, spaces, jumps])

    def _picked(self, pick: Pick | None) -> None:
        if pick is None:
            self.pick_info.content = "No picked pose."
            self.pick_clear.disabled = True
            return
        drawn = ("shown in blue beside the tracked body" if pick.markers is not None
                 else "no model to decode it")
        self.pick_info.content = f"**picked** {pick.describe()}  \n{drawn}"
        self.pick_clear.disabled = False
