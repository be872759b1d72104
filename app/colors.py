"""The app's colours, in one place so the scene, the 2D overlay, the plots and the legends agree.

Pure numpy: the weight colour scale (:func:`weight_colors`), the fading trail
(:func:`trail_colors`), the body colours, and the HTML legends that explain them.
"""

from __future__ import annotations

import numpy as np

TRACKED_RGB = (230, 120, 30)
TRUTH_RGB = (40, 170, 90)
PICKED_RGB = (60, 110, 230)
LIT_RGB = (255, 90, 20)
"""Graph links taken by a jump at this frame."""
LINK_RGB = (130, 130, 150)
TRAJECTORY_RGB = (90, 90, 160)
CANDIDATE_RGB = (200, 40, 160)
TRAIL_LIGHT_RGB = (235, 190, 150)
COMPARE_RGB = ((150, 60, 200), (200, 40, 60), (30, 150, 170), (120, 80, 40))
"""The tracked bodies (and curves) of compared runs, in order."""

_STOPS = np.array([[40, 30, 110], [30, 110, 170], [40, 180, 120], [250, 220, 40]], np.float64)
WEIGHT_RANGE = (-2.0, 2.0)
"""The weight colour scale spans log10(P * w) from -2 (a hundredth of the uniform weight 1/P,
or less) to +2 (a hundred times it, or more); 0 is the uniform weight."""


def scale_colors(x: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours of values x in [0, 1] on the dark-blue -> yellow scale."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0) * (len(_STOPS) - 1)
    lo = np.minimum(np.floor(x).astype(np.intp), len(_STOPS) - 2)
    frac = (x - lo)[:, None]
    return (_STOPS[lo] * (1.0 - frac) + _STOPS[lo + 1] * frac).astype(np.uint8)


def weight_colors(weights: np.ndarray) -> np.ndarray:
    """(P, 3) uint8 colours of particle weights on a log scale relative to the uniform weight
    (:data:`WEIGHT_RANGE`), so differences show whether the weights are spread or peaked: a
    scale relative to the heaviest particle paints nearly every particle the same dark colour
    once one particle dominates."""
    w = np.asarray(weights, dtype=np.float64)
    lo, hi = WEIGHT_RANGE
    log_pw = np.log10(np.maximum(w * max(len(w), 1), 1e-300))
    return scale_colors((log_pw - lo) / (hi - lo))


def hex_color(rgb) -> str:
    return "#{:02x}{:02x}{:02x}".format(*(int(c) for c in rgb))


def swatch_legend(entries: list[tuple[str, tuple[int, int, int], str]]) -> str:
    """HTML legend rows: (label, colour, style) with style "fill", "outline" or "line"."""
    rows = []
    for label, rgb, style in entries:
        color = hex_color(rgb)
        if style == "line":
            box = f"width:18px;height:0;border-top:3px solid {color};margin-top:6px"
        elif style == "outline":
            box = f"width:12px;height:12px;border:2px solid {color}"
        else:
            box = f"width:14px;height:14px;background:{color}"
        rows.append(f'<span style="display:inline-flex;align-items:center;gap:4px;'
                    f'margin-right:10px"><span style="display:inline-block;{box}"></span>'
                    f"{label}</span>")
    return f'<div style="font-size:12px;line-height:20px">{"".join(rows)}</div>'


def weight_scale_legend() -> str:
    """HTML colour bar of the particle weight scale, with its ticks."""
    stops = ", ".join(hex_color(c) for c in scale_colors(np.linspace(0, 1, 9)))
    lo, hi = WEIGHT_RANGE
    ticks = "".join(f"<span>{label}</span>" for label in
                    (f"≤{lo:g}", f"{(lo + 0) / 2:g}", "0 = 1/P", f"{hi / 2:g}", f"≥{hi:g}"))
    return ('<div style="font-size:11px">particle weight, log10(P·w)'
            f'<div style="height:10px;background:linear-gradient(to right, {stops})"></div>'
            f'<div style="display:flex;justify-content:space-between">{ticks}</div></div>')


def trail_colors(n: int) -> np.ndarray:
    """(n, 2, 3) uint8 colours of n trail segments, fading from light (oldest) to the tracked
    body's colour (newest)."""
    fade = np.linspace(0.25, 1.0, n)[:, None, None]
    light = np.array(TRAIL_LIGHT_RGB, np.float64)
    colors = light + (np.array(TRACKED_RGB, np.float64) - light) * fade
    return np.broadcast_to(colors, (n, 2, 3)).astype(np.uint8)
