"""Inter-transition candidates by short-term PCA (paper section 3.2; Xu, Takagi, Yoneyama 2010).

Human motion is nearly linear over a fraction of a second, so a PCA of the joint positions in a
short sliding window describes the local motion by its first principal component (PC1). The PC1
coordinate of each frame (in the window centred on it) swings back and forth with the motion: its
peaks and valleys are the instants where the motion turns (in walking, the extreme stride poses
around heel strike, one per half gait cycle). Those frames are the candidates b_i where a particle
may jump to another latent space.

PC1's sign is arbitrary in every window; it is flipped to agree with the previous window's PC1 so
that the coordinate is one continuous signal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gpdmgraph.motion.features import FeatureSpec


@dataclass(frozen=True)
class CandidateSettings:
    """Settings of the short-term PCA candidate detector."""

    window: int = 41
    """Frames in the sliding PCA window (odd; 41 frames = 0.68 s at 60 Hz, inside the paper's
    0.5-1 s). Shorter windows follow faster motion; longer ones smooth the PC1 signal."""

    min_separation: int = 12
    """A peak (valley) must be the largest (smallest) PC1 value within this many frames on each
    side (0.2 s at 60 Hz): this removes jitter extrema yet keeps one per half gait cycle."""


def body_positions(spec: FeatureSpec, X: np.ndarray) -> np.ndarray:
    """(T, 3J) joint positions (mm) of pose vectors with the root fixed over the origin.

    The ground position and heading are held fixed so that PCA sees the body's own movement, not
    its travel across the room.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    n = len(X)
    positions = spec.joint_positions(X, np.zeros((n, 2)), np.zeros(n))
    return positions.reshape(n, -1)


def short_term_pc1(positions: np.ndarray, window: int) -> np.ndarray:
    """(T,) PC1 coordinate of each frame in the PCA window centred on it.

    ``positions`` is (T, F). Windows are clipped at the ends of the sequence. Each window's PC1
    points the same way as the previous window's (non-negative dot product).
    """
    Y = np.asarray(positions, dtype=float)
    T = len(Y)
    half = max(1, int(window) // 2)
    coord = np.zeros(T)
    previous = None
    for t in range(T):
        block = Y[max(0, t - half):min(T, t + half + 1)]
        centre = block.mean(axis=0)
        _, _, vt = np.linalg.svd(block - centre, full_matrices=False)
        pc1 = vt[0]
        if previous is not None and pc1 @ previous < 0:
            pc1 = -pc1
        previous = pc1
        coord[t] = (Y[t] - centre) @ pc1
    return coord


def extrema(signal: np.ndarray, min_separation: int) -> np.ndarray:
    """Sorted frames of the peaks and valleys of a 1-D signal.

    A frame is a peak if it holds the largest value within ``min_separation`` frames on each side
    (clipped at the ends) and is neither the first nor the last frame; valleys likewise. Ties keep
    the first frame of a plateau.
    """
    s = np.asarray(signal, dtype=float)
    T = len(s)
    if T < 3:
        return np.zeros(0, dtype=np.int64)
    sep = max(1, int(min_separation))
    padded_hi = np.pad(s, sep, constant_values=-np.inf)
    padded_lo = np.pad(s, sep, constant_values=np.inf)
    windows_hi = np.lib.stride_tricks.sliding_window_view(padded_hi, 2 * sep + 1)
    windows_lo = np.lib.stride_tricks.sliding_window_view(padded_lo, 2 * sep + 1)
    first_max = np.argmax(windows_hi, axis=1) == sep
    first_min = np.argmin(windows_lo, axis=1) == sep
    keep = first_max | first_min
    keep[[0, -1]] = False
    return np.flatnonzero(keep).astype(np.int64)


def detect_candidates(
    spec: FeatureSpec, X: np.ndarray, settings: CandidateSettings = CandidateSettings()
) -> np.ndarray:
    """Candidate frames (0-based, sorted) of one training sequence of pose vectors (T, D)."""
    pc1 = short_term_pc1(body_positions(spec, X), settings.window)
    return extrema(pc1, settings.min_separation)
