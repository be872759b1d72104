"""Where a particle goes on: the training timeline, the windowed pose match, the landing rule.

Shared by the GPDM graph and the switching baseline, so that the two differ only in *when* a
particle jumps (issue #12). Everything here is computed once per model from its training frames;
at tracking time a jump costs table look-ups and one nearest-neighbour query per space.

* **Phase.** A particle's phase is the training frame g nearest its latent point in its own
  space (a k-d tree per space); its *offset* is ``z - Z[g]``.
* **Match.** ``W[g, h]`` is the Eq. 8 distance of training frames g and h, plus a pelvis-height
  term, averaged over the frames ``-window..window`` around both (along each one's own training
  sequence): two frames match when their poses, heights *and their motion* agree, as in motion
  graphs.
* **Targets.** A jump from phase g *to target n* puts the particle where the dynamics take it to
  training frame n at the next intra-transition: on ``Z[prev(n)]`` when n's predecessor lies in
  n's space, else (n opens its space) on the space's *virtual predecessor*, the latent point the
  space's mean dynamics carry to its first frame. The cost of target n is ``W[g, prev(n)]``: the
  particle's own frame against the frame before n. So a particle at a segment's last frame that
  follows the link lands where it reaches the next segment's first frame, and one that follows
  the training trajectory through the link reproduces the training poses frame by frame.
* **Landing** keeps the particle's offset, scaled by the ratio of the two spaces' latent spreads.
* **Ends.** At its space's last frame a particle goes on: through the link to the next segment of
  its training sequence, or, at the end of a sequence, to the best-matching target anywhere,
  an earlier cycle of its own sequence included (its motion's continuation elsewhere in the
  training data). No particle freezes.
* **Targets with a future.** A jump's target has at least ``MIN_RUN`` frames of its sequence
  after it, so that no particle is passed from one sequence's end to another's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial import cKDTree

from gpdmgraph.motion.distance import quat_distance

ROW_BLOCK = 128
"""Rows of the frame-distance matrix computed at once (bounds the (rows, N, M) temporary)."""

MIN_RUN = 30
"""A jump's target must have this many frames (0.5 s at 60 Hz) of its training sequence after
it (or half the longest sequence, if shorter): a target near a sequence's end would only pass
the particle on to another end, and particles ping-ponged between the ends of two takes,
repeating a few frames while the video walked on."""

LOOP_GAP = 10
"""At a sequence's end a particle may go back to an earlier cycle of the same sequence, but not
to one of the last this many frames (that would step back, not go on)."""


@dataclass(frozen=True)
class Timeline:
    """The stacked training frames (the order of ``LatentSpaces``) in training-sequence time."""

    space: np.ndarray
    """(N,) latent space of each frame."""
    next: np.ndarray
    """(N,) the following frame of the same training sequence, -1 at its end."""
    prev: np.ndarray
    """(N,) the frame before, -1 at a sequence's start."""
    sequence: np.ndarray
    """(N,) the training sequence of each frame."""
    time: np.ndarray
    """(N,) each frame's index in its training sequence."""

    def remaining(self) -> np.ndarray:
        """(N,) frames of its training sequence after each frame."""
        last = np.zeros(len(self.space), dtype=np.int64)
        np.maximum.at(last, self.sequence, self.time)
        return last[self.sequence] - self.time

    def shifted(self, offset: int) -> np.ndarray:
        """(N,) the frame ``offset`` steps on (back when negative) along the sequence, or -1."""
        idx = np.arange(len(self.space))
        step = self.next if offset > 0 else self.prev
        for _ in range(abs(offset)):
            idx = np.where(idx >= 0, step[np.maximum(idx, 0)], -1)
        return idx


def build_timeline(frames_per_space: list[int], segments: list, segment_space: np.ndarray
                   ) -> Timeline:
    """The training-time order of the stacked frames: space k's frames are its segments' frames,
    in the order the segments are listed."""
    n = int(sum(frames_per_space))
    seq, t = np.empty(n, np.int64), np.empty(n, np.int64)
    offset = 0
    for k, count in enumerate(frames_per_space):
        mine = [s for s, sk in zip(segments, segment_space, strict=True) if sk == k]
        start = offset
        for s in mine:
            seq[offset:offset + s.n_frames] = s.sequence
            t[offset:offset + s.n_frames] = np.arange(s.first, s.last + 1)
            offset += s.n_frames
        if offset - start != count:
            raise ValueError(f"space {k} has {count} frames, its segments {offset - start}")
    where = {(int(a), int(b)): i for i, (a, b) in enumerate(zip(seq, t, strict=True))}
    nxt = np.array([where.get((int(a), int(b) + 1), -1) for a, b in zip(seq, t, strict=True)])
    prv = np.array([where.get((int(a), int(b) - 1), -1) for a, b in zip(seq, t, strict=True)])
    space = np.concatenate([np.full(c, k) for k, c in enumerate(frames_per_space)])
    return Timeline(space.astype(np.int64), nxt.astype(np.int64), prv.astype(np.int64), seq, t)


def windowed_distances(quats: np.ndarray, weights: np.ndarray, heights: np.ndarray,
                       timeline: Timeline, window: int, height_mm: float) -> np.ndarray:
    """(N, N) ``W``: Eq. 8 between frames plus ``(height difference / height_mm)**2`` of their
    decoded pelvis heights (Eq. 8 has no root height, and a jump must not move the body up or
    down), averaged over the ``2 window + 1`` frames around both (offsets where either sequence
    has no frame are left out)."""
    n = len(quats)
    D = np.empty((n, n))
    for a in range(0, n, ROW_BLOCK):
        D[a:a + ROW_BLOCK] = quat_distance(quats[a:a + ROW_BLOCK], quats, weights)
    if height_mm > 0:
        D += ((heights[:, None] - heights[None, :]) / height_mm) ** 2
    total, count = np.zeros((n, n)), np.zeros((n, n))
    for offset in range(-window, window + 1):
        idx = timeline.shifted(offset) if offset else np.arange(n)
        ok = idx >= 0
        sel = np.ix_(np.flatnonzero(ok), np.flatnonzero(ok))
        total[sel] += D[np.ix_(idx[ok], idx[ok])]
        count[sel] += 1
    return total / np.maximum(count, 1)


def virtual_predecessor(gpdm) -> np.ndarray:
    """(d,) the latent point the GPDM's mean dynamics carry to its first training point: where a
    particle lands so that its next intra-transition reaches the space's first frame."""
    Z = gpdm.Z_
    target = Z[0]
    start = 2 * Z[0] - Z[1] if len(Z) > 1 else Z[0]
    fit = least_squares(lambda z: gpdm.predict_next(z[None])[0][0] - target, start,
                        xtol=1e-10, ftol=1e-10, max_nfev=200)
    return fit.x


class Continuation:
    """The landing tables of one model's spaces (see the module docstring)."""

    def __init__(self, gpdms: list, Z: np.ndarray, quats: np.ndarray, weights: np.ndarray,
                 heights: np.ndarray, timeline: Timeline, spread: np.ndarray, window: int,
                 height_mm: float) -> None:
        self.timeline = timeline
        self.n_spaces = len(gpdms)
        self.Z = Z
        self.spread = spread
        self.W = windowed_distances(quats, weights, heights, timeline, window, height_mm)
        tl = timeline
        starts = np.concatenate([[0], np.cumsum([len(g.Z_) for g in gpdms])])
        self._starts = starts
        self._trees = [cKDTree(Z[starts[k]:starts[k + 1]]) for k in range(self.n_spaces)]
        vpred = np.stack([virtual_predecessor(g) for g in gpdms])
        # Target n: land on Z[prev(n)] when prev(n) is in n's space, else on its space's virtual
        # predecessor; a target needs a predecessor to be matched against.
        remaining = tl.remaining()
        self.target_ok = (tl.prev >= 0) & (remaining >= min(MIN_RUN, int(remaining.max()) // 2))
        inside = self.target_ok & (tl.space[np.maximum(tl.prev, 0)] == tl.space)
        self.landing = np.where(inside[:, None], Z[np.maximum(tl.prev, 0)], vpred[tl.space])
        # cost[g, n] = W[g, prev(n)]: particle phase g going on to target n.
        self.cost = np.where(self.target_ok[None, :], self.W[:, np.maximum(tl.prev, 0)], np.inf)
        self.end_target = self._end_targets()
        self.best_in_space, self.best_in_space_cost = self._best_per_space()

    def _end_targets(self) -> np.ndarray:
        """(N,) where a particle at each frame must go on (-1 inside its space): the next frame
        of its sequence when that lies in another space (a link), else at a sequence's end the
        best-matching target anywhere, its own sequence's earlier cycles included (the same
        walker at the same speed; targets whose predecessor lies within ``LOOP_GAP`` frames
        of the end are left out, they would only step back), -1 if the model has one space."""
        tl = self.timeline
        n = len(tl.space)
        out = np.full(n, -1, dtype=np.int64)
        nxt = tl.next
        link = (nxt >= 0) & (tl.space[np.maximum(nxt, 0)] != tl.space)
        out[link] = nxt[link]
        ends = np.flatnonzero(nxt < 0)
        if self.n_spaces > 1 and len(ends):
            before = np.maximum(tl.prev, 0)
            near = ((tl.sequence[None, before] == tl.sequence[ends][:, None])
                    & (tl.time[ends][:, None] - tl.time[None, before] < LOOP_GAP))
            cost = np.where(near, np.inf, self.cost[ends])
            other = tl.space[None, :] != tl.space[ends][:, None]
            none = ~np.isfinite(cost).any(axis=1, keepdims=True)   # tiny models only
            cost = np.where(none & other, self.W[ends][:, np.maximum(tl.prev, 0)], cost)
            out[ends] = np.argmin(cost, axis=1)
        return out

    def _best_per_space(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, K) the best target in each space for each phase frame, and its cost."""
        n, K = len(self.timeline.space), self.n_spaces
        best = np.zeros((n, K), dtype=np.int64)
        cost = np.full((n, K), np.inf)
        for k in range(K):
            cols = np.flatnonzero((self.timeline.space == k) & self.target_ok)
            if len(cols):
                j = np.argmin(self.cost[:, cols], axis=1)
                best[:, k] = cols[j]
                cost[:, k] = self.cost[np.arange(n), cols[j]]
        return best, cost

    def open_spaces(self, phase: np.ndarray, space: np.ndarray) -> np.ndarray:
        """(P, K) bool: the other spaces that have a target for each particle's phase (a space
        whose frames all lie near its sequence's end has none)."""
        open_ = np.isfinite(self.best_in_space_cost[phase])
        open_[np.arange(len(phase)), space] = False
        return open_

    def uniform_targets(self, phase: np.ndarray, open_: np.ndarray,
                        rng: np.random.Generator) -> np.ndarray:
        """(P,) for each particle the best target in a space drawn uniformly among its open
        spaces (``open_``, rows of :meth:`open_spaces`): the switching jump's landing."""
        cum = np.cumsum(open_, axis=1)
        pick = np.floor(rng.random(len(phase)) * np.maximum(cum[:, -1], 1))
        other = np.minimum((cum <= pick[:, None]).sum(axis=1), self.n_spaces - 1)
        return self.best_in_space[phase, other]

    def phase(self, space: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(P,) each particle's nearest training frame (stacked index) in its own space."""
        out = np.empty(len(space), dtype=np.int64)
        for k in np.unique(space):
            m = space == k
            out[m] = self._trees[k].query(z[m])[1] + self._starts[k]
        return out

    def land(self, phase: np.ndarray, target: np.ndarray, z: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
        """Spaces and latent points of particles (phase g, latent z) jumping to targets n: the
        landing point of n plus the particle's offset ``z - Z[g]`` scaled by the ratio of the
        spaces' spreads (the landing noise is the caller's, ``LatentSpaces.jump``)."""
        src = self.timeline.space[phase]
        dest = self.timeline.space[target]
        scale = (self.spread[dest] / self.spread[src])[:, None]
        return dest, self.landing[target] + scale * (z - self.Z[phase])


def systematic_select(groups: np.ndarray, p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(P,) bool: particle i selected with probability ``p[i]`` (<= 1), and in each group the
    number selected is the group's sum of p rounded down or up (Eq. 14: counts follow the
    probabilities and the particle counts, not independent coin flips)."""
    p = np.clip(np.asarray(p, dtype=float), 0.0, 1.0)
    order = np.argsort(groups, kind="stable")
    g, q = groups[order], p[order]
    cum = np.cumsum(q)
    first = np.r_[True, g[1:] != g[:-1]]
    base = np.maximum.accumulate(np.where(first, cum - q, 0.0))
    u = rng.random(len(g))
    u = u[np.maximum.accumulate(np.where(first, np.arange(len(g)), 0))]
    hi = np.floor(cum - base + u)
    lo = np.floor(cum - q - base + u)
    out = np.zeros(len(p), dtype=bool)
    out[order] = hi > lo
    return out
