"""The latent spaces every dynamics model shares: K GPDMs with their training frames.

A particle is a space index k and a latent point z in that space. :class:`LatentSpaces` holds
the GPDMs, their training frames (poses, latent points, joint quaternions for Eq. 8), and does
what the GPDM graph and both baselines do alike: seeding (``gpdmgraph.graph.seeding``),
intra-transition (each GPDM's dynamics plus noise of its predictive variance) and decoding (the
mean latent-to-pose mapping), all vectorised over particles; every random draw comes from the
generator passed in.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from gpdmgraph.errors import FitError
from gpdmgraph.gp import GPDM
from gpdmgraph.graph import refine, seeding
from gpdmgraph.graph.continuation import Continuation, build_timeline
from gpdmgraph.graph.segment import Segment
from gpdmgraph.motion.distance import joint_weights, paired_distance, quat_distance
from gpdmgraph.motion.features import ROOT_TERMS, FeatureSpec
from gpdmgraph.motion.skeleton import marker_error


@dataclass(frozen=True)
class TransitionSettings:
    """How particles move within and between spaces; saved with the model.

    Distances are Eq. 8 values (see ``gpdmgraph.motion.distance``), here averaged over a few
    frames around both poses (``match_window``, see ``gpdmgraph.graph.continuation``). On walking,
    a pose is 0.005-0.05 from the same gait phase in other cycles and 0.7-1.0 from the opposite
    phase.
    """

    jump_threshold: float = 0.1
    """A particle can take a candidate's exit when its match there costs less than this."""

    jump_scale: float = 0.03
    """tau of Eq. 7: the jump probability at match cost d is rate * exp(-d / tau)."""

    jump_threshold_median: float = 0.0
    """When above 0, the threshold is set per model from its own match costs: this many times
    the median, over its in-space frames, of each frame's best match to another space, and
    ``jump_scale`` in the same ratio to it as the two fixed numbers (so 3.5 gives walking about
    the fixed 0.1 and 0.03, and a kata, whose frames match other spaces 7 times worse,
    a comparable share of frames with an exit). 0: the fixed ``jump_threshold``. Paired on the
    fixture of 2026-12-21 (``benchmarks/retrack.py --set jump_threshold_median=3.5``, 3.5 -
    fixed): walking +0.9 mm [-0.5, +2.5], jogging +1.1 [-3.8, +6.4] (10 cells x 2 filter seeds),
    gesture -12.4 [-47.1, +24.5] (4 cells x 5), against the switching GPDM's lead of 48.8 there:
    the kata's truth needs jumps between unlike poses that no similar-pose rule offers."""

    jump_rate: float = 0.3
    """Jump probability to a candidate that matches the particle's frame exactly."""

    link_rate: float = 1.0
    """Probability that a particle at its space's last frame goes on through the link (or, at a
    training sequence's end, to the best match elsewhere); below 1 some stay and slow down."""

    landing_noise: float = 0.05
    """Std of the noise added to a landing latent point, as a fraction of the destination
    space's latent spread (the std of its training latent points)."""

    dynamics_noise: float = 3.0
    """Intra-transition noise variance as a multiple of the GPDM's predictive variance."""

    init_noise: float = 0.05
    """Std of the initial particles around their seeds, as a fraction of the latent spread."""

    switch_probability: float = 0.1
    """Per-frame switching probability of the switching baseline."""

    jump_floor: float = 0.0
    """The graph's smallest per-frame probability of leaving a space: a particle leaves with the
    larger of its candidates' probability and this, and one that leaves by the floor goes to a
    uniformly chosen other space, landing on its best continuation there (as the switching
    baseline does at ``switch_probability``). 0: candidates and links only (the paper's graph).
    With 0.1 (``gpdmgraph train --jump-floor 0.1``) the graph is the switching GPDM plus its
    candidates' state-dependent jumps. Why it helps: on the paper's graph the particles crowd
    into the truth's take, so the weighted mean of their markers gains less from averaging than
    the switching GPDM's (walking: 19.3 against 21.3 mm, with particles as good one by one;
    ``benchmarks/estimate_spread.py``). Paired on the README's Table 3 cells (10 cells x 2
    filter seeds, ``benchmarks/retrack.py --set jump_floor=0.1``, 0.1 - 0): walking -1.5 mm
    [-1.9, -1.2], jogging -0.2 [-3.0, +2.3], gesture -41.6 [-61.0, -24.2]; on held-out cells
    (seeds 10-19, new fits and renders, 1 filter seed): walking -2.0 [-2.6, -1.3], jogging +0.6
    [-3.8, +3.8], gesture -49.8 [-95.2, -14.7]. Against the switching GPDM it is then within the
    spread on the held-out cells (walking +0.0, jogging -3.7 [-12.0, +3.1], gesture +0.5
    [-26.1, +25.9]): the candidates add nothing measurable to the constant rate; across takes it
    fails 3 of 10 runs (none without it), and the graph's own way of moving between spaces
    (Fig. 7) is lost, so the default stays the paper's."""

    match_window: int = 2
    """Frames on each side over which two frames' poses are compared (their motion matched)."""

    landing_window: int = 5
    """A candidate's exit lands on the best match among this many frames on each side of it."""

    match_height_mm: float = 30.0
    """A pelvis-height difference of this many mm costs as much as Eq. 8 distance 1 in a match
    (squared), so that a jump keeps the body's height."""

    seed_temperature: float = 0.5
    """Eq. 12's scale as a fraction of the mean seed distance: q(c) = exp(-d_c / (t * mean d))."""

    landing_refine_steps: int = 0
    """Gauss-Newton steps that move a jumper's landing point so that its next pose continues the
    particle's own predicted next pose (``gpdmgraph.graph.refine``); 0 (the default): land on
    the target's point plus the offset, unrefined. Links (a space's last frame) and jumps whose
    target matches worse than ``refine_max_cost`` are never refined. On the walking graph 3
    steps take a jump's one-step Eq. 8 error from 19.5x to 13.0x staying's
    (``benchmarks/jump_bounds.py``), but tracking does not follow: paired on Table 3's cells
    (10 cells x 2 filter seeds, refined - unrefined) the graph moves by -19.7 mm [-52.3, +10.1]
    on gesture, -0.5 [-1.4, +0.5] walking, -1.2 [-6.6, +4.7] jogging, and the switching GPDM
    (same landing) gets worse on gesture, +24.2 [+9.1, +40.0] (1 step: +15.6 [+1.0, +29.9])."""

    refine_max_cost: float = 0.1
    """Only jumps whose target matches the particle's frame better than this (match cost, as
    ``jump_threshold``) are refined: a far target is another motion (refining every jump, the
    switching GPDM on gesture: +36.6 mm [+9.6, +71.0] paired)."""

    refine_height_mm: float = 60.0
    """In the refinement's residual a pelvis-height difference of this many mm weighs as much as
    Eq. 8 distance 1 (squared). On the walking graph (``benchmarks/jump_bounds.py``) 30 mm keeps
    the pelvis within 1.2 mm but the pose at 15.8x staying's error, 60 mm 2.4 mm and 13.0x, no
    height term 4.5 mm and 11.3x (the best landing point's bound: 11.0x)."""


@dataclass(frozen=True)
class Candidates:
    """The inter-transition candidates b_i (I of them)."""

    poses: np.ndarray
    """(I, D) pose vector of each candidate (its training frame's pose)."""
    space: np.ndarray
    """(I,) int, the latent space (segment) each candidate lies in."""
    frame: np.ndarray
    """(I,) int, the candidate's frame in its training sequence (0-based)."""
    latent: np.ndarray
    """(I, d) its latent point in its space."""

    def __len__(self) -> int:
        return len(self.space)




@dataclass(eq=False)
class LatentSpaces:
    """K GPDMs with their training frames: what every model shares."""

    spec: FeatureSpec
    gpdms: list[GPDM]
    segments: list[Segment]
    segment_space: np.ndarray
    settings: TransitionSettings = field(default_factory=TransitionSettings)

    def __post_init__(self) -> None:
        if not self.gpdms:
            raise FitError("a model needs at least one GPDM")
        self.segment_space = np.asarray(self.segment_space, dtype=np.int64)
        self._weights = joint_weights(self.spec)
        self._space_of = np.concatenate(
            [np.full(len(g.Z_), k) for k, g in enumerate(self.gpdms)]).astype(np.int64)
        self._Z = np.vstack([g.Z_ for g in self.gpdms])
        self._quats = self.spec.joint_quaternions(np.vstack([g.Y_ for g in self.gpdms]))
        first = np.zeros(len(self._Z), dtype=bool)
        last = np.zeros(len(self._Z), dtype=bool)
        offset = 0
        for g in self.gpdms:
            for n in g.sequence_lengths_:
                first[offset], last[offset + n - 1] = True, True
                offset += n
        self._seq_first, self._seq_last = first, last
        self._spread = np.array([float(np.std(g.Z_)) for g in self.gpdms])

    @property
    def n_spaces(self) -> int:
        return len(self.gpdms)

    @property
    def latent_dim(self) -> int:
        return int(self.gpdms[0].latent_dim)

    @property
    def frames_per_space(self) -> list[int]:
        return [len(g.Z_) for g in self.gpdms]

    def training_poses(self) -> np.ndarray:
        """(N, D) every training frame, in training order."""
        return np.vstack([g.Y_ for g in self.gpdms])

    def training_points(self) -> tuple[np.ndarray, np.ndarray]:
        """(N,) space and (N, d) latent point of every training frame, in training order."""
        return self._space_of.copy(), self._Z.copy()

    def reconstruction(self) -> np.ndarray:
        """(N, D) the mean-prediction reconstruction (Eq. 10) of every training frame."""
        return np.vstack([g.reconstruct() for g in self.gpdms])

    def reconstruction_errors(self) -> np.ndarray:
        """(N,) Eq. 9 per training frame: pose distance to the reconstruction."""
        return paired_distance(self.spec, self.training_poses(), self.reconstruction())

    def reconstruction_error_mm(self) -> np.ndarray:
        """(N,) mean 15-marker error (mm) of the reconstruction, both bodies at one root."""
        Y, R = self.training_poses(), self.reconstruction()
        ground, heading = np.zeros((len(Y), 2)), np.zeros(len(Y))
        return marker_error(self.spec.markers(R, ground, heading),
                            self.spec.markers(Y, ground, heading))

    def _distances(self, quats: np.ndarray, pose_quats: np.ndarray) -> np.ndarray:
        return quat_distance(pose_quats, quats, self._weights)

    def seed_weights(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eqs. 11-13: seed frames (indices into the training frames) and their p(c); see
        :func:`gpdmgraph.graph.seeding.seed_weights`."""
        q0 = self.spec.joint_quaternions(np.asarray(pose, dtype=float).reshape(1, -1))
        dist = self._distances(self._quats, q0)[0]
        return seeding.seed_weights(dist, self._seq_first, self._seq_last,
                                    self.settings.seed_temperature)

    def initial_particles(
        self, pose: np.ndarray, n: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """Eqs. 11-14: P^c = p(c) * n particles around each seed's latent point (largest
        remainder rounding), Gaussian with std ``init_noise`` times the space's latent spread."""
        seeds, p = self.seed_weights(pose)
        idx = np.repeat(seeds, seeding.largest_remainder(p, int(n)))
        space = self._space_of[idx]
        noise = self.settings.init_noise * self._spread[space][:, None]
        z = self._Z[idx] + noise * rng.standard_normal((len(idx), self.latent_dim))
        return space, z

    def intra_transition(
        self, space: np.ndarray, z: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """Each space's dynamics mean plus Gaussian noise of its predictive variance (scaled)."""
        space = np.asarray(space)
        out = np.empty_like(np.asarray(z, dtype=float))
        noise = rng.standard_normal(out.shape)
        for k, g in enumerate(self.gpdms):
            m = space == k
            if not np.any(m):
                continue
            mean, var = g.predict_next(z[m])
            out[m] = mean + np.sqrt(self.settings.dynamics_noise * var)[:, None] * noise[m]
        return out

    def decode(self, space: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The mean pose (P, D) of each particle's latent point in its space."""
        space = np.asarray(space)
        out = np.empty((len(space), self.spec.dim))
        for k, g in enumerate(self.gpdms):
            m = space == k
            if np.any(m):
                out[m] = g.pose_mean(z[m])
        return out

    @functools.cached_property
    def _refine_weights(self) -> np.ndarray:
        """(D,) pose-vector weights of the landing refinement's residual (see
        ``gpdmgraph.graph.refine``): sqrt(Eq. 8 weight) / 2 per joint component, the tilt 1 / 2,
        the pelvis height 1 / ``refine_height_mm``, root velocities 0."""
        spec = self.spec
        joint_of_column = np.nonzero(spec.keep)[0] + 1
        position = {int(j): i + 1 for i, j in enumerate(spec.moving_joints)}
        w = np.zeros(spec.dim)
        w[:len(joint_of_column)] = 0.5 * np.sqrt(
            self._weights[[position[int(j)] for j in joint_of_column]])
        root = spec.dim - len(ROOT_TERMS)
        height_mm = self.settings.refine_height_mm
        w[root] = 1.0 / height_mm if height_mm > 0 else 0.0
        w[root + 1:root + 3] = 0.5 * np.sqrt(self._weights[0])
        return w

    def refine_landing(self, space: np.ndarray, z: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """(P, d) landing points z (P, d) in spaces ``space`` (P,) moved by
        ``landing_refine_steps`` Gauss-Newton steps so that each one's next decoded pose nears
        ``goal`` (P, D), its own predicted next pose (:mod:`gpdmgraph.graph.refine`)."""
        space = np.asarray(space, dtype=np.int64)
        out = np.array(z, dtype=float)
        steps = int(self.settings.landing_refine_steps)
        if steps <= 0:
            return out
        for k in np.unique(space):
            m = space == k
            out[m] = refine.refine(self.gpdms[k], out[m], goal[m], self._refine_weights,
                                   float(self._spread[k]), steps)
        return out

    def jump(self, phase: np.ndarray, target: np.ndarray, space: np.ndarray, z: np.ndarray,
             refined: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Spaces and latent points of jumpers (their phases, targets, spaces and latent points):
        the landing rule of :meth:`Continuation.land`, the landing refined where ``refined``
        and the target's match cost is under ``refine_max_cost`` (to each jumper's own
        predicted next pose), then the landing noise."""
        cont, s = self.continuation, self.settings
        dest, landed = cont.land(phase, target, z)
        fine = np.zeros(0, dtype=np.int64)
        if s.landing_refine_steps > 0:
            fine = np.flatnonzero(refined & (cont.cost[phase, target] < s.refine_max_cost))
        if len(fine):
            own = self.decode(space[fine], self.intra_mean(space[fine], z[fine]))
            landed[fine] = self.refine_landing(dest[fine], landed[fine], own)
        if s.landing_noise > 0:
            landed = landed + s.landing_noise * self._spread[dest][:, None] \
                * rng.standard_normal(z.shape)
        return dest, landed

    def intra_mean(self, space: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(P, d) each space's mean dynamics step, no noise."""
        space = np.asarray(space)
        out = np.empty_like(np.asarray(z, dtype=float))
        for k in np.unique(space):
            m = space == k
            out[m] = self.gpdms[k].dynamics_mean(z[m])
        return out

    def at_space_end(self, space: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(P,) True for particles (space, latent z) at their space's last training frame: the
        inter-transition takes them on through the space's link (at a take's end, to its best
        continuation elsewhere), whatever the candidates say."""
        g = self.continuation.phase(np.asarray(space, dtype=np.int64), np.atleast_2d(z))
        return self.continuation.end_target[g] >= 0

    @functools.cached_property
    def continuation(self) -> Continuation:
        """The landing tables of these spaces (built on first use, with the settings' windows
        as they are then)."""
        timeline = build_timeline(self.frames_per_space, self.segments, self.segment_space)
        heights = self.training_poses()[:, self.spec.dim - len(ROOT_TERMS)]
        return Continuation(self.gpdms, self._Z, self._quats, self._weights, heights, timeline,
                            self._spread, self.settings.match_window,
                            self.settings.match_height_mm)
