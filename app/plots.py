"""Data and settings of the app's uPlot plots: the weight histogram of one frame, the ESS's
resampling threshold, fixed ranges, and the cursor point every time plot shows at the current
frame."""

from __future__ import annotations

import numpy as np

HIST_BINS = 24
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


def fixed_scales(x_range: tuple[float, float], y_range: tuple[float, float]) -> dict:
    """uPlot scales with fixed ranges (and x as numbers, not unix time). viser's client sends
    data updates without rescaling, and a plot whose ranges are automatic loses them when it
    is updated while its tab is hidden: it then draws nothing."""
    return {"x": {"time": False, "auto": False, "range": [float(x_range[0]), float(x_range[1])]},
            "y": {"auto": False, "range": [float(y_range[0]), float(y_range[1])]}}


def nice_top(values: np.ndarray) -> float:
    """A little above the largest finite value, rounded up to a tenth of its power of ten,
    for a plot's fixed y range."""
    v = np.asarray(values, dtype=np.float64)
    top = float(np.max(v[np.isfinite(v)])) if np.isfinite(v).any() else 0.0
    if top <= 0:
        return 1.0
    step = 10.0 ** np.floor(np.log10(top)) / 10.0
    return float(np.ceil(top * 1.05 / step) * step)


def time_range(n_frames: int) -> tuple[float, float]:
    return 0.0, float(max(n_frames - 1, 1))


def resampling_rule(settings: dict, n_particles: int) -> tuple[float, str]:
    """The ESS below which the run's filter resampled, and the rule in words. This filter
    resamples systematically at every frame (and between annealing layers), which is the
    threshold ESS < P: every frame is below it."""
    layers = int(settings.get("annealing_layers", 1) or 1)
    extra = f", and between its {layers} annealing layers" if layers > 1 else ""
    rule = f"resampled when ESS < {n_particles}: every frame{extra}"
    tracked = float(settings.get("likelihood_scale", 1.0))   # runs before tempering: 1
    lost = float(settings.get("lost_likelihood_scale", 1.0))
    if tracked != 1.0 or lost != 1.0:
        rule += f"; weights by likelihood^{tracked:g} (tracked), ^{lost:g} (lost)"
    return float(n_particles), rule
