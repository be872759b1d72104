"""The GPDM graph (paper section 3): K GPDMs, the candidates b_i and the segment-end links.

A particle whose pose is near (Eq. 8) a candidate b_i of another space jumps to b_i's latent
point there with a probability that falls with the distance (Eq. 7); the end of each segment
also links to the start of the next segment of the same training sequence, so a particle that
reaches the end of a segment can go on.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gpdmgraph.errors import FitError
from gpdmgraph.gp import GPDM
from gpdmgraph.graph.segment import Segment
from gpdmgraph.graph.spaces import Candidates, LatentSpaces, TransitionSettings
from gpdmgraph.motion.features import FeatureSpec


@dataclass
class _Exits:
    """Every way out of a space: candidates first, then segment-end links."""

    quats: np.ndarray  # (E, M, 4) trigger poses' joint quaternions
    allowed: np.ndarray  # (K, E) bool, whether a particle in space k may take exit e
    is_link: np.ndarray  # (E,) bool, a segment-end link (else a candidate)
    to_space: np.ndarray  # (E,) destination space
    to_latent: np.ndarray  # (E, d) destination latent point



class GPDMGraph(LatentSpaces):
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
        self.links = segment_links(segments)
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



def segment_links(segments: Sequence[Segment]) -> np.ndarray:
    """(L, 2) links k -> k' where segment k' continues segment k in the same sequence."""
    links = [(k, j) for k, a in enumerate(segments) for j, b in enumerate(segments)
             if a.sequence == b.sequence and b.first == a.last + 1]
    return np.array(links, dtype=np.int64).reshape(-1, 2)

