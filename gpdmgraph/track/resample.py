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


def space_counts(mass: np.ndarray, heads: np.ndarray, floor: float = 0.0,
                 eligible: np.ndarray | None = None) -> np.ndarray:
    """Particle counts (K,) for K spaces (mixture components) that sum to ``heads.sum()``.

    ``mass`` (K,) holds the spaces' mixture weights (sum 1), ``heads`` (K,) their particle
    counts now. With ``floor`` 0 each space keeps its head count (Vermaak, Doucet and Perez's
    mixture tracking: a space's weight moves, its particles do not). With ``floor`` > 0 the
    counts follow the mixture weights, but each ``eligible`` space (default: every space with
    particles and positive mass) gets at least ``floor`` of them, so that one lucky frame of
    one space does not empty the others; the floors are capped so that they fit. Shares are
    water-filled (spaces under the floor are raised to it, the rest shared by mass) and rounded
    by largest remainder, so the counts are deterministic.
    """
    mass = np.asarray(mass, dtype=np.float64)
    heads = np.asarray(heads, dtype=np.int64)
    total = int(heads.sum())
    if floor <= 0.0:
        return heads.copy()
    if eligible is None:
        eligible = heads > 0
    eligible = np.asarray(eligible, dtype=bool) & (heads > 0) & (mass > 0.0)
    floor = min(float(floor), 1.0 / max(int(eligible.sum()), 1))
    raised = np.zeros(len(mass), dtype=bool)
    for _ in range(len(mass) + 1):   # each pass raises one more space at least, or stops
        rest = 1.0 - floor * raised.sum()
        share = np.where(raised, floor, mass * rest / max(mass[~raised].sum(), 1e-300))
        low = eligible & ~raised & (share < floor)
        if not low.any():
            break
        raised |= low
    share = share / share.sum()
    exact = share * total
    counts = np.floor(exact).astype(np.int64)
    short = total - int(counts.sum())
    if short > 0:
        counts[np.argsort(counts - exact, kind="stable")[:short]] += 1
    return counts


def mixture_resample(weights: np.ndarray, space: np.ndarray, counts: np.ndarray,
                     rng: np.random.Generator, mass: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Resample within each space separately (Vermaak, Doucet and Perez 2003, mixture tracking).

    ``weights`` (P,) are normalised, ``space`` (P,) each particle's space in 0..K-1, ``counts``
    (K,) how many particles each space gets (``space_counts``; a space with no particle must
    get none). Each space draws its count by systematic resampling on its own normalised
    weights (one uniform offset per space). Returns the indices (sum(counts),) and the new
    particles' weights: a space's mixture weight (the sum of its particles' weights) spread
    evenly over its new particles, renormalised over the spaces that got any (``mass`` (K,)
    replaces the sums, e.g. mixed with a switching prior). Vectorised over particles: one sort
    and one ``searchsorted``.
    """
    weights = np.asarray(weights, dtype=np.float64)
    space = np.asarray(space, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    k = len(counts)
    heads = np.bincount(space, minlength=k)
    if np.any((counts > 0) & (heads == 0)):
        raise ValueError("a space with no particle cannot be resampled into")
    own = np.bincount(space, weights, minlength=k)
    carried = own if mass is None else np.asarray(mass, dtype=np.float64)
    mass = own
    order = np.argsort(space, kind="stable")
    g, w = space[order], weights[order]
    # Each space's weights normalised within it (uniform where its mass is 0), laid end to end
    # as g + the cumulative share within g, which ends at exactly g + 1.
    within = np.where(mass[g] > 0.0, w / np.where(mass[g] > 0.0, mass[g], 1.0), 1.0 / heads[g])
    start = np.concatenate([[0], np.cumsum(heads)])
    csum = np.cumsum(within)
    local = csum - np.concatenate([[0.0], csum])[start[g]]
    local[start[1:][heads > 0] - 1] = 1.0
    key = g + local
    draw = np.repeat(np.arange(k), counts)
    first = np.concatenate([[0], np.cumsum(counts)])
    j = np.arange(len(draw)) - first[draw]
    positions = draw + (rng.random(k)[draw] + j) / counts[draw]
    picked = np.searchsorted(key, positions, side="right")
    picked = np.clip(picked, start[draw], start[draw + 1] - 1)
    kept = np.where(counts > 0, carried, 0.0)
    per = kept / max(kept.sum(), 1e-300) / np.maximum(counts, 1)
    return order[picked], per[draw]
