"""Data and settings of the app's uPlot plots: the weight histogram of one frame, the ESS over
time with the frames where the weights had degenerated marked, and the cursor point every
time plot shows at the current frame."""

from __future__ import annotations

import numpy as np

HIST_BINS = 24
PALETTE = ("#e07820", "#2860c0", "#30a050", "#a030a0", "#c03030", "#606060")
NUMERIC_X = {"x": {"time": False, "auto": True}}
"""uPlot reads x as unix time unless told otherwise."""
CURSOR_SERIES = {"label": "cursor", "stroke": "#000000", "width": 0,
                 "points": {"show": True, "size": 9, "fill": "#000000"}}


def cursor(y: np.ndarray, t: int) -> np.ndarray:
    """A series that is NaN except at frame t, where it is y[t]: the cursor point."""
    out = np.full(len(y), np.nan)
    if 0 <= t < len(y):
        out[t] = y[t]
    return out


def weight_histogram(weights: np.ndarray, bins: int = HIST_BINS) -> tuple[np.ndarray, np.ndarray]:
    """A stair-step outline (x, y) of the histogram of log10(P * w) (0 = the uniform weight
    1/P), from -3 to log10(P); weights below 10^-3 / P land in the first bin."""
    w = np.asarray(weights, dtype=np.float64)
    p = max(len(w), 1)
    top = max(np.log10(p), 0.5)
    x = np.clip(np.log10(np.maximum(w * p, 1e-12)), -3.0, top)
    counts, edges = np.histogram(x, bins=bins, range=(-3.0, top))
    xs = np.repeat(edges, 2)
    ys = np.concatenate([[0.0], np.repeat(counts.astype(np.float64), 2), [0.0]])
    return xs, ys


def degenerate_frames(ess: np.ndarray, n_particles: int, fraction: float = 0.5) -> np.ndarray:
    """Boolean (T,) frames whose ESS fell below ``fraction`` of the particles (where an
    adaptive filter would resample; this filter resamples every frame)."""
    return np.asarray(ess, dtype=np.float64) < fraction * n_particles
