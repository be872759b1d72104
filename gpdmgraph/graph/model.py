"""The GPDM graph (paper section 3) and its two baselines, behind one DynamicsModel protocol.

All three models hold K GPDMs learned on the training motion (K = 1 for the single GPDM) and
move particles, each a space index k and a latent point z, for the latent-space particle filter:

* :class:`GPDMGraph`: state-dependent inter-transitions. A particle whose pose is near (Eq. 8) a
  candidate b_i of another space jumps to b_i's latent point there with a probability that falls
  with the distance (Eq. 7); the end of each segment also links to the start of the next segment
  of the same training sequence, so a particle that reaches the end of a segment can go on.
* :class:`SwitchingGPDM`: the same spaces, a constant switching probability per frame (Chen et
  al. 2009, as the paper's baseline).
* :class:`SingleGPDM`: one GPDM on all training data, no inter-transitions.

They share initialisation (Eqs. 11-14), intra-transition (the GPDM dynamics plus noise from its
predictive variance) and decoding (the mean latent-to-pose mapping), all vectorised over
particles; every random draw comes from the generator passed in.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from gpdmgraph.errors import FitError, InputError
from gpdmgraph.gp import GPDM
from gpdmgraph.graph.candidates import CandidateSettings, detect_candidates
from gpdmgraph.graph.segment import Segment, SegmentSettings, segment_sequences
from gpdmgraph.motion.distance import joint_weights, paired_distance, quat_distance
from gpdmgraph.motion.features import FeatureSpec
from gpdmgraph.motion.motion import Motion
from gpdmgraph.motion.skeleton import marker_error


@dataclass(frozen=True)
class TransitionSettings:
    """How particles move within and between spaces; saved with the model.

    Distances are Eq. 8 values (see ``gpdmgraph.motion.distance``). On walking, a candidate's
    pose is 0.005-0.05 from the same gait phase in other cycles and 0.7-1.0 from the opposite
    phase; a pose mid-way between two candidates is about 0.15-0.3 from the nearest one.
    """

    jump_threshold: float = 0.1
    """A particle is near a candidate (or a segment end) when its pose is closer than this."""

    jump_scale: float = 0.03
    """tau of Eq. 7: the jump probability to an exit at distance d is rate * exp(-d / tau)."""

    jump_rate: float = 0.3
    """Jump probability to a candidate whose pose equals the particle's."""

    link_rate: float = 0.9
    """Probability at distance 0 of continuing from a segment's last frame into the next segment
    (a segment's own dynamics have nowhere to go after its last frame)."""

    landing_noise: float = 0.05
    """Std of the noise added to a landing latent point, as a fraction of the destination
    space's latent spread (the std of its training latent points)."""

    dynamics_noise: float = 3.0
    """Intra-transition noise variance as a multiple of the GPDM's predictive variance."""

    init_noise: float = 0.05
    """Std of the initial particles around their seeds, as a fraction of the latent spread."""

    switch_probability: float = 0.1
    """Per-frame switching probability of the switching baseline."""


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


@dataclass
class _Exits:
    """Every way out of a space: candidates first, then segment-end links."""

    quats: np.ndarray  # (E, M, 4) trigger poses' joint quaternions
    allowed: np.ndarray  # (K, E) bool, whether a particle in space k may take exit e
    is_link: np.ndarray  # (E,) bool, a segment-end link (else a candidate)
    to_space: np.ndarray  # (E,) destination space
    to_latent: np.ndarray  # (E, d) destination latent point


@dataclass(eq=False)
class _Spaces:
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
        """Eqs. 11-13: seed frames (indices into the training frames) and their p(c).

        Seeds are training frames whose distance to ``pose`` is under the mean distance over all
        training frames and at a local minimum along time within its sequence (Eq. 11); their
        weights are q(c) = exp(-dist_c / sum_i dist_i), normalised (Eqs. 12-13). If no frame
        qualifies (fewer than three frames), the nearest frame is the one seed.
        """
        q0 = self.spec.joint_quaternions(np.asarray(pose, dtype=float).reshape(1, -1))
        dist = self._distances(self._quats, q0)[0]
        prev = np.where(self._seq_first, np.inf, np.roll(dist, 1))
        nxt = np.where(self._seq_last, np.inf, np.roll(dist, -1))
        seeds = np.flatnonzero((dist < dist.mean()) & (dist <= prev) & (dist <= nxt))
        if len(seeds) == 0:
            seeds = np.array([int(np.argmin(dist))])
        total = dist[seeds].sum()
        q = np.exp(-dist[seeds] / total) if total > 0 else np.ones(len(seeds))
        return seeds, q / q.sum()

    def initial_particles(
        self, pose: np.ndarray, n: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """Eqs. 11-14: P^c = p(c) * n particles around each seed's latent point (largest
        remainder rounding), Gaussian with std ``init_noise`` times the space's latent spread."""
        seeds, p = self.seed_weights(pose)
        counts = _largest_remainder(p, int(n))
        idx = np.repeat(seeds, counts)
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

    def _land(self, space: np.ndarray, z: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Landing points z (n, d) plus landing noise scaled by each destination's spread."""
        noise = self.settings.landing_noise * self._spread[space][:, None]
        return z + noise * rng.standard_normal(z.shape)


class GPDMGraph(_Spaces):
    """K GPDMs (one per segment), the candidates b_i and the segment-boundary links.

    Exits from a space are the candidates of every other space and the link from the space's
    segment end to the next segment of the same training sequence. Exit e is taken with
    probability ``p_e = rate_e * exp(-dist_e / jump_scale)`` when the particle's pose is within
    ``jump_threshold`` of e's trigger pose (the candidate's pose; for a link, the segment's last
    training pose), else 0 (Eq. 7). A particle leaves with probability ``1 - prod_e (1 - p_e)`` and
    then takes exit e with probability ``p_e / sum p``; so the expected number of particles that
    go through exit e is the sum of their p_e, which follows the distances as Eq. 14 does.
    Jumpers land on the exit's latent point (the candidate's, or the next segment's first) plus
    small noise.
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
        self.links = _segment_links(segments)
        self._exits = self._build_exits()

    def _build_exits(self) -> _Exits:
        K, c = self.n_spaces, self.candidates
        link_from, link_to = self.links[:, 0], self.links[:, 1]
        trigger = np.vstack([c.poses] + [self.gpdms[k].Y_[-1:] for k in link_from])
        allowed = np.concatenate([c.space[None, :] != np.arange(K)[:, None],
                                  link_from[None, :] == np.arange(K)[:, None]], axis=1)
        to_latent = np.vstack([c.latent.reshape(-1, self.latent_dim)]
                              + [self.gpdms[k].Z_[:1] for k in link_to])
        return _Exits(
            quats=self.spec.joint_quaternions(trigger.reshape(-1, self.spec.dim)),
            allowed=allowed,
            is_link=np.arange(len(c) + len(link_to)) >= len(c),
            to_space=np.concatenate([c.space, link_to]).astype(np.int64),
            to_latent=to_latent,
        )

    def candidate_distances(self, poses: np.ndarray) -> np.ndarray:
        """(P, I) Eq. 8 distances of particle poses (P, D) to the candidates."""
        pq = self.spec.joint_quaternions(np.atleast_2d(poses))
        return self._distances(self._exits.quats[: len(self.candidates)], pq)

    def exit_probabilities(self, space: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """(P, E) probability of each exit (I candidates, then the links) for each particle."""
        e, s = self._exits, self.settings
        dist = self._distances(e.quats, self.spec.joint_quaternions(np.atleast_2d(poses)))
        # rates from the settings as they are now, so a changed TransitionSettings takes effect
        rate = np.where(e.is_link, s.link_rate, s.jump_rate)
        p = rate * np.exp(-dist / s.jump_scale)
        return np.where((dist < s.jump_threshold) & e.allowed[np.asarray(space)], p, 0.0)

    def jump_probability(self, space: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """(P,) probability that each particle leaves its space this frame."""
        return 1.0 - np.prod(1.0 - self.exit_probabilities(space, poses), axis=1)

    def inter_transition(
        self, space: np.ndarray, z: np.ndarray, poses: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        space = np.asarray(space, dtype=np.int64)
        new_space, new_z = space.copy(), np.array(z, dtype=float, copy=True)
        counts = np.zeros((self.n_spaces, self.n_spaces), dtype=np.int64)
        if self._exits.is_link.size == 0:
            return new_space, new_z, counts
        p = self.exit_probabilities(space, poses)
        leave = rng.random(len(space)) < 1.0 - np.prod(1.0 - p, axis=1)
        jumpers = np.flatnonzero(leave)
        if len(jumpers) == 0:
            return new_space, new_z, counts
        cum = np.cumsum(p[jumpers], axis=1)
        pick = rng.random(len(jumpers)) * cum[:, -1]
        exit_ = np.minimum((cum <= pick[:, None]).sum(axis=1), cum.shape[1] - 1)
        dest = self._exits.to_space[exit_]
        new_space[jumpers] = dest
        new_z[jumpers] = self._land(dest, self._exits.to_latent[exit_], rng)
        np.add.at(counts, (space[jumpers], dest), 1)
        return new_space, new_z, counts


class SwitchingGPDM(_Spaces):
    """The switching baseline: the graph's spaces, a constant switching probability.

    Each frame each particle switches with probability ``switch_probability`` (whatever its
    state) to a uniformly chosen other space, landing on the training latent point of that space
    whose pose is nearest (Eq. 8) its current pose, plus the same landing noise as the graph.
    """

    method = "switching"

    @classmethod
    def from_graph(cls, graph: GPDMGraph, switch_probability: float | None = None) -> SwitchingGPDM:
        """The baseline on a learned graph's GPDMs (the setting defaults to the graph's)."""
        settings = graph.settings
        if switch_probability is not None:
            if not 0.0 <= switch_probability <= 1.0:
                raise InputError(f"switch_probability must be in [0, 1], got {switch_probability}")
            settings = replace(settings, switch_probability=float(switch_probability))
        return cls(graph.spec, graph.gpdms, graph.segments, graph.segment_space, settings)

    def jump_probability(self, space: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """(P,) the constant switching probability (0 with one space)."""
        p = self.settings.switch_probability if self.n_spaces > 1 else 0.0
        return np.full(len(np.asarray(space)), p)

    def inter_transition(
        self, space: np.ndarray, z: np.ndarray, poses: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        space = np.asarray(space, dtype=np.int64)
        new_space, new_z = space.copy(), np.array(z, dtype=float, copy=True)
        K = self.n_spaces
        counts = np.zeros((K, K), dtype=np.int64)
        if K == 1:
            return new_space, new_z, counts
        jumpers = np.flatnonzero(rng.random(len(space)) < self.settings.switch_probability)
        dest = (space[jumpers] + rng.integers(1, K, size=len(jumpers))) % K
        pq = self.spec.joint_quaternions(np.atleast_2d(poses)[jumpers])
        land = np.empty((len(jumpers), self.latent_dim))
        for k in range(K):
            m = dest == k
            if np.any(m):
                frames = np.flatnonzero(self._space_of == k)
                nearest = np.argmin(self._distances(self._quats[frames], pq[m]), axis=1)
                land[m] = self._Z[frames[nearest]]
        new_space[jumpers] = dest
        new_z[jumpers] = self._land(dest, land, rng)
        np.add.at(counts, (space[jumpers], dest), 1)
        return new_space, new_z, counts


class SingleGPDM(_Spaces):
    """One GPDM on all training data (the paper's original-GPDM baseline): K = 1, no jumps."""

    method = "gpdm"

    def jump_probability(self, space: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """(P,) zeros: a single space has nowhere to jump."""
        return np.zeros(len(np.asarray(space)))

    def inter_transition(
        self, space: np.ndarray, z: np.ndarray, poses: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (np.asarray(space, dtype=np.int64).copy(), np.array(z, dtype=float, copy=True),
                np.zeros((1, 1), dtype=np.int64))


Model = GPDMGraph | SingleGPDM
"""What a model file holds."""


def dynamics_for(
    model: Model, method: str, switch_probability: float | None = None
) -> GPDMGraph | SwitchingGPDM | SingleGPDM:
    """The DynamicsModel for a tracking method; a model trained for another method -> InputError.

    ``graph`` and ``switching`` take a graph model, ``gpdm`` a model trained with --method gpdm.
    """
    if method == "gpdm":
        if not isinstance(model, SingleGPDM):
            raise InputError("--method gpdm needs a model trained with --method gpdm; this model "
                             "is a GPDM graph (use --method graph or switching)")
        return model
    if method in ("graph", "switching"):
        if not isinstance(model, GPDMGraph):
            raise InputError(f"--method {method} needs a model trained with --method graph; this "
                             "model is a single GPDM (use --method gpdm)")
        return model if method == "graph" else SwitchingGPDM.from_graph(model, switch_probability)
    raise InputError(f"unknown method {method!r}; expected graph, gpdm or switching")


def learn_graph(
    spec: FeatureSpec,
    sequences: Sequence[np.ndarray],
    segment_settings: SegmentSettings | None = None,
    candidate_settings: CandidateSettings | None = None,
    settings: TransitionSettings = TransitionSettings(),
    callback: Callable[[int, int], None] | None = None,
) -> GPDMGraph:
    """Segment (Table 1), detect candidates per sequence (short-term PCA), build the graph."""
    start = time.perf_counter()
    segment_settings = segment_settings or SegmentSettings()
    candidate_settings = candidate_settings or CandidateSettings()
    sequences = [np.asarray(X, dtype=float) for X in sequences]
    fits = segment_sequences(spec, sequences, segment_settings, callback)
    segments = [f.segment for f in fits]
    poses, spaces, frames, latents = [], [], [], []
    for i, X in enumerate(sequences):
        for t in detect_candidates(spec, X, candidate_settings):
            k = next(k for k, s in enumerate(segments)
                     if s.sequence == i and s.first <= t <= s.last)
            poses.append(X[t])
            spaces.append(k)
            frames.append(int(t))
            latents.append(fits[k].gpdm.Z_[t - segments[k].first])
    d = segment_settings.latent_dim
    candidates = Candidates(
        poses=np.array(poses, dtype=float).reshape(-1, spec.dim),
        space=np.array(spaces, dtype=np.int64), frame=np.array(frames, dtype=np.int64),
        latent=np.array(latents, dtype=float).reshape(-1, d))
    graph = GPDMGraph(spec, [f.gpdm for f in fits], segments, candidates, settings)
    graph.learn_seconds_ = time.perf_counter() - start
    return graph


def learn_single(
    spec: FeatureSpec,
    sequences: Sequence[np.ndarray],
    gpdm: GPDM | None = None,
    settings: TransitionSettings = TransitionSettings(),
) -> SingleGPDM:
    """One GPDM on all training sequences (default: 100 iterations x 3 rounds, d = 3)."""
    start = time.perf_counter()
    sequences = [np.asarray(X, dtype=float) for X in sequences]
    model = (gpdm or GPDM(latent_dim=3, max_iter=100, n_rounds=3)).fit(sequences)
    segments = [Segment(i, 0, len(X) - 1) for i, X in enumerate(sequences)]
    single = SingleGPDM(spec, [model], segments, np.zeros(len(segments)), settings)
    single.learn_seconds_ = time.perf_counter() - start
    return single


def _segment_links(segments: Sequence[Segment]) -> np.ndarray:
    """(L, 2) links k -> k' where segment k' continues segment k in the same sequence."""
    links = [(k, j) for k, a in enumerate(segments) for j, b in enumerate(segments)
             if a.sequence == b.sequence and b.first == a.last + 1]
    return np.array(links, dtype=np.int64).reshape(-1, 2)


def _largest_remainder(p: np.ndarray, n: int) -> np.ndarray:
    """Integer counts summing to n, as close as possible to p * n (Eq. 14)."""
    raw = np.asarray(p, dtype=float) * n
    counts = np.floor(raw).astype(np.int64)
    short = n - int(counts.sum())
    if short > 0:
        counts[np.argsort(-(raw - counts), kind="stable")[:short]] += 1
    return counts


METHODS = ("graph", "gpdm")
"""What ``learn_model`` learns: a GPDM graph, or one GPDM on all the training data."""


def learn_model(
    motions: Sequence[Motion],
    method: str,
    segment_settings: SegmentSettings | None = None,
    callback: Callable[[int, int], None] | None = None,
) -> Model:
    """Fit the pose-vector layout to training motions (each its own sequence) and learn a
    model of them with the default settings; ``callback(done, total)`` follows a graph's
    segmentation."""
    if method not in METHODS:
        raise InputError(f"unknown training method {method!r}; expected graph or gpdm")
    if not motions:
        raise InputError("training needs at least one mocap sequence")
    spec = FeatureSpec.fit(list(motions))
    sequences = [spec.encode(m) for m in motions]
    if method == "gpdm":
        return learn_single(spec, sequences)
    return learn_graph(spec, sequences, segment_settings, callback=callback)
