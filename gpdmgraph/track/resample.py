"""Particle weights in log space and systematic resampling, as small pure functions (filterpy)."""

from __future__ import annotations

import numpy as np


def normalise_log_weights(log_weights: np.ndarray) -> np.ndarray:
    """Normalised weights (P,) that sum to 1, from unnormalised log weights, without overflow."""
    log_weights = np.asarray(log_weights, dtype=np.float64)
    finite = np.isfinite(log_weights)
    if not finite.any():
        return np.full(log_weights.shape, 1.0 / log_weights.size)
    shifted = np.where(finite, log_weights - log_weights[finite].max(), -np.inf)
    weights = np.exp(shifted)
    return weights / weights.sum()


def log_sum_exp(log_values: np.ndarray) -> float:
    """log(sum(exp(log_values))) without overflow (-inf for an empty or all -inf array); numpy
    only, as scipy's logsumexp costs about 0.1 ms a call here."""
    log_values = np.asarray(log_values, dtype=np.float64)
    finite = np.isfinite(log_values)
    if not finite.any():
        return -np.inf
    top = log_values[finite].max()
    return float(top + np.log(np.exp(log_values[finite] - top).sum()))


def effective_sample_size(weights: np.ndarray) -> float:
    """Kish's effective sample size ``1 / sum(w^2)`` of normalised weights: P when uniform."""
    weights = np.asarray(weights, dtype=np.float64)
    return float(1.0 / np.sum(weights * weights))


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices (P,) drawn by systematic resampling: one uniform offset, P evenly spaced points.

    Low variance (each particle is copied floor(P w) or ceil(P w) times) and O(P).
    """
    weights = np.asarray(weights, dtype=np.float64)
    n = weights.size
    positions = (rng.random() + np.arange(n)) / n
    cumulative = np.cumsum(weights)
    cumulative[-1] = 1.0
    return np.minimum(np.searchsorted(cumulative, positions, side="right"), n - 1)
