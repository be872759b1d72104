"""The GPDM graph (paper section 3): K GPDMs, the candidates b_i and the segment-end links.

A particle whose motion matches (Eq. 8 over a few frames) the motion around a candidate b_i of
another space jumps there with a probability that falls with the match cost (Eq. 7); it lands
where the motion goes on and keeps its own offset (``gpdmgraph.graph.continuation``). At its
space's last frame a particle goes on through the link to the next segment (or, at a training
sequence's end, to its best match in another space).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from gpdmgraph.errors import FitError
from gpdmgraph.gp import GPDM
from gpdmgraph.graph.continuation import systematic_select
from gpdmgraph.graph.segment import Segment
from gpdmgraph.graph.spaces import Candidates, LatentSpaces, TransitionSettings
from gpdmgraph.motion.features import FeatureSpec


class GPDMGraph(LatentSpaces):
    """K GPDMs (one per segment), the candidates b_i and the segment-boundary links.

    Each frame (the paper's step 3), for a particle at phase g (its nearest training frame):

    * at its space's last frame it goes on with probability ``link_rate`` through the link to the
      next segment of its training sequence, or at a sequence's end to the best-matching frame
      of any other space;
    * elsewhere, each candidate b_i of another space offers an exit whose cost d_i is the best
      match of the particle's frame among the ``landing_window`` frames around b_i, and whose
      probability is ``jump_rate * exp(-d_i / jump_scale)`` when d_i < ``jump_threshold``
      (Eq. 7). The particle leaves with the largest of these probabilities (nearby candidates do
      not add up) and takes exit i with probability proportional to its own.

    How many particles of a space leave is the sum of their probabilities, rounded (systematic
    selection, as Eq. 14 sets particle counts from probabilities); which ones, by those
    probabilities. A jumper lands on its best-matching frame's landing point, keeping its offset.
    """

    method = "graph"

    def __init__(
        self,
        spec: FeatureSpec,
        gpdms: list[GPDM],
        segments: list[Segment],
        candidates: Candidates,
        settings: TransitionSettings = TransitionSettings(),
    ):
        super().__init__(spec, gpdms, segments, np.arange(len(gpdms)), settings)
        if len(segments) != len(gpdms):
            raise FitError(f"{len(gpdms)} GPDMs but {len(segments)} segments")
        self.candidates = candidates
        self.links = segment_links(segments)

    @functools.cached_property
    def _exits(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, I) for every phase frame and candidate: the best landing target near the
        candidate (stacked frame index) and its match cost (inf within the candidate's own
        space or where no target qualifies)."""
        c, cont = self.candidates, self.continuation
        starts = np.concatenate([[0], np.cumsum(self.frames_per_space)])
        n, w = len(cont.timeline.space), self.settings.landing_window
        target = np.zeros((n, len(c)), dtype=np.int64)
        cost = np.full((n, len(c)), np.inf)
        for i, (k, frame) in enumerate(zip(c.space, c.frame, strict=True)):
            local = int(frame) - self.segments[k].first
            lo, hi = starts[k] + max(0, local + 1 - w), starts[k] + min(
                self.frames_per_space[k] - 1, local + 1 + w)
            cols = np.arange(lo, hi + 1)
            j = np.argmin(cont.cost[:, cols], axis=1)
            target[:, i] = cols[j]
            cost[:, i] = cont.cost[np.arange(n), cols[j]]
            cost[cont.timeline.space == k, i] = np.inf
        return target, cost

    @functools.cached_property
    def jump_limits(self) -> tuple[float, float]:
        """The exits' threshold and Eq. 7's tau: the settings' fixed numbers, or with
        ``jump_threshold_median`` that many times this model's median best match to another
        space (over in-space frames) and tau in the fixed numbers' ratio to it."""
        s = self.settings
        if s.jump_threshold_median <= 0.0:
            return s.jump_threshold, s.jump_scale
        threshold = s.jump_threshold_median * median_best_match(self)
        return threshold, threshold * s.jump_scale / s.jump_threshold

    def _exit_p(self, cost: np.ndarray) -> np.ndarray:
        """Eq. 7 on exit costs: rate * exp(-cost / tau) below the threshold, else 0."""
        threshold, scale = self.jump_limits
        rate = self.settings.jump_rate
        return np.where(cost < threshold, rate * np.exp(-cost / scale), 0.0)

    def exit_probabilities(self, space: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(P, I) probability of each candidate's exit for particles at latent z in ``space``
        (0 at a space's last frame, where the particle goes on through its link instead)."""
        cont = self.continuation
        g = cont.phase(np.asarray(space, dtype=np.int64), np.atleast_2d(z))
        p = self._exit_p(self._exits[1][g])
        p[cont.end_target[g] >= 0] = 0.0
        return p

    def jump_probability(self, space: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(P,) probability that each particle (space, latent z) leaves its space this frame."""
        p = self.exit_probabilities(space, z).max(axis=1, initial=0.0)
        return np.where(self.at_space_end(space, z), self.settings.link_rate, p)

    def inter_transition(
        self, space: np.ndarray, z: np.ndarray, poses: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Jumps by the particles' latent states (the poses are not needed: a particle's phase
        frame stands for its pose)."""
        s, cont = self.settings, self.continuation
        space = np.asarray(space, dtype=np.int64)
        z = np.asarray(z, dtype=float)
        new_space, new_z = space.copy(), z.copy()
        counts = np.zeros((self.n_spaces, self.n_spaces), dtype=np.int64)
        if self.n_spaces == 1:
            return new_space, new_z, counts
        g = cont.phase(space, z)
        end = cont.end_target[g]
        at_end = end >= 0
        targets, costs = self._exits
        p = self._exit_p(costs[g])
        p[at_end] = 0.0
        p_candidates = p.max(axis=1, initial=0.0)
        open_ = cont.open_spaces(g, space)
        floor = np.where(open_.any(axis=1), s.jump_floor, 0.0)
        leave_p = np.where(at_end, s.link_rate, np.maximum(p_candidates, floor))
        leave = np.flatnonzero(systematic_select(space, leave_p, rng))
        if len(leave) == 0:
            return new_space, new_z, counts
        target = end[leave]
        free = ~at_end[leave]
        # A leaver takes a candidate's exit with the candidates' share of its probability, else
        # the floor's uniform jump.
        by_floor = np.zeros(len(leave), dtype=bool)
        if s.jump_floor > 0.0:
            by_floor = free & (rng.random(len(leave)) * leave_p[leave] >= p_candidates[leave])
        if np.any(by_floor):
            floor_leavers = leave[by_floor]
            target[by_floor] = cont.uniform_targets(g[floor_leavers], open_[floor_leavers], rng)
        free &= ~by_floor
        if np.any(free) and p.shape[1]:
            cum = np.cumsum(p[leave[free]], axis=1)
            pick = rng.random(int(free.sum())) * cum[:, -1]
            exit_ = np.minimum((cum <= pick[:, None]).sum(axis=1), cum.shape[1] - 1)
            target[free] = targets[g[leave[free]], exit_]
        dest, landed = self.jump(g[leave], target, space[leave], z[leave], ~at_end[leave], rng)
        new_space[leave], new_z[leave] = dest, landed
        np.add.at(counts, (space[leave], dest), 1)
        return new_space, new_z, counts


def median_best_match(model: LatentSpaces) -> float:
    """The median, over a model's in-space frames (not a space's last), of each frame's best
    match cost to a target in another space: how alike its spaces' motions are (walking about
    0.03, jogging 0.07, the gesture kata 0.2)."""
    cont = model.continuation
    other = cont.best_in_space_cost.copy()
    other[np.arange(len(other)), cont.timeline.space] = np.inf
    best = other[cont.end_target < 0].min(axis=1, initial=np.inf)
    best = best[np.isfinite(best)]
    return float(np.median(best)) if len(best) else 0.0


def segment_links(segments: Sequence[Segment]) -> np.ndarray:
    """(L, 2) links k -> k' where segment k' continues segment k in the same sequence."""
    links = [(k, j) for k, a in enumerate(segments) for j, b in enumerate(segments)
             if a.sequence == b.sequence and b.first == a.last + 1]
    return np.array(links, dtype=np.int64).reshape(-1, 2)

