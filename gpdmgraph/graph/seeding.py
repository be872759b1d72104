"""Seeding the particles from a first-frame pose: the paper's Eqs. 11-14.

Seeds are training frames whose pose is close to the first frame's (Eq. 11); each gets a weight
p(c) (Eqs. 12-13) and P^c = p(c) * P particles (Eq. 14, largest-remainder rounding).
"""

from __future__ import annotations

import numpy as np


def seed_weights(dist: np.ndarray, seq_first: np.ndarray, seq_last: np.ndarray,
                 temperature: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Seed frames and their p(c), from the Eq. 8 distance (N,) of every training frame to the
    first pose; ``seq_first``/``seq_last`` (N,) mark each training sequence's first/last frame.

    Seeds are training frames whose distance is under the mean distance over all training
    frames and at a local minimum along time within its sequence (Eq. 11); their weights are
    q(c) = exp(-dist_c / (temperature * mean_i dist_i)), normalised (Eqs. 12-13). The paper's
    Eq. 12 divides by the *sum* of the seeds' distances, which with 17 seeds makes the weights
    almost equal (0.056-0.061 for distances 0.036-0.286 on walking); dividing by a fraction of
    the mean gives a close seed clearly more particles than a far one, whatever the number of
    seeds. If no frame qualifies (fewer than three frames), the nearest frame is the one seed.
    """
    prev = np.where(seq_first, np.inf, np.roll(dist, 1))
    nxt = np.where(seq_last, np.inf, np.roll(dist, -1))
    seeds = np.flatnonzero((dist < dist.mean()) & (dist <= prev) & (dist <= nxt))
    if len(seeds) == 0:
        seeds = np.array([int(np.argmin(dist))])
    scale = float(temperature) * float(dist[seeds].mean())
    q = np.exp(-(dist[seeds] - dist[seeds].min()) / scale) if scale > 0 else np.ones(len(seeds))
    return seeds, q / q.sum()


def largest_remainder(p: np.ndarray, n: int) -> np.ndarray:
    """Integer counts summing to n, as close as possible to p * n (Eq. 14)."""
    raw = np.asarray(p, dtype=float) * n
    counts = np.floor(raw).astype(np.int64)
    short = n - int(counts.sum())
    if short > 0:
        counts[np.argsort(-(raw - counts), kind="stable")[:short]] += 1
    return counts
