"""The protocol every dynamics model implements for the latent-space particle filter.

The GPDM graph and its two baselines (one GPDM; switching GPDM) all move particles that live in
one of K latent spaces: a particle is a space index k and a latent point z in that space. The
filter (``gpdmgraph.track.filter``) only talks to a model through this protocol, so all three
methods run through the same filter with the same particle count and likelihood budget. The global
root (ground position, heading) is carried by the filter, not the model.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from gpdmgraph.motion.features import FeatureSpec


@runtime_checkable
class DynamicsModel(Protocol):
    """Latent dynamics for P particles at once; every method is vectorised over particles."""

    spec: FeatureSpec
    """Pose-vector layout the model's poses use."""

    @property
    def n_spaces(self) -> int:
        """K, the number of latent spaces (1 for a single GPDM)."""

    @property
    def latent_dim(self) -> int:
        """d, the dimension of every latent space."""

    def initial_particles(
        self, pose: np.ndarray, n: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """Seeds from a first-frame pose (D,) by Eqs. 11-14: spaces (n,), latent points (n, d)."""

    def inter_transition(
        self, space: np.ndarray, z: np.ndarray, poses: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Jumps between spaces given the particles' poses (P, D).

        Returns new spaces (P,), new latent points (P, d), and jump counts (K, K) where entry
        [k, k'] counts particles that went from space k to space k' this frame.
        """

    def intra_transition(
        self, space: np.ndarray, z: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """Latent points at the next frame (P, d): each space's dynamics mean plus its noise."""

    def decode(self, space: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Pose vectors (P, D): the mean of each particle's space's latent-to-pose mapping."""

    def training_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Every training frame's space (N,) and latent point (N, d): where the filter's
        search for a lost body looks (``FilterSettings.relocate_search``)."""
