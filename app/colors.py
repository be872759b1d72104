"""The app's colours, in one place so the scene, the 2D overlay, the plots and the legends agree.

Pure numpy: the weight colour scale (:func:`weight_colors`), the fading trail
(:func:`trail_colors`) and the body colours.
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

_STOPS = np.array([[40, 30, 110], [30, 110, 170], [40, 180, 120], [250, 220, 40]], np.float64)


def weight_colors(weights: np.ndarray) -> np.ndarray:
    """(P, 3) uint8 colours of particle weights, scaled to the frame's largest weight."""
    w = np.asarray(weights, dtype=np.float64)
    top = w.max() if w.size and w.max() > 0 else 1.0
    x = np.clip(w / top, 0.0, 1.0) * (len(_STOPS) - 1)
    lo = np.minimum(np.floor(x).astype(np.intp), len(_STOPS) - 2)
    frac = (x - lo)[:, None]
    return (_STOPS[lo] * (1.0 - frac) + _STOPS[lo + 1] * frac).astype(np.uint8)


def trail_colors(n: int) -> np.ndarray:
    """(n, 2, 3) uint8 colours of n trail segments, fading from light (oldest) to the tracked
    body's colour (newest)."""
    fade = np.linspace(0.25, 1.0, n)[:, None, None]
    light = np.array(TRAIL_LIGHT_RGB, np.float64)
    colors = light + (np.array(TRACKED_RGB, np.float64) - light) * fade
    return np.broadcast_to(colors, (n, 2, 3)).astype(np.uint8)
