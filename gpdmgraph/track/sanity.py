"""The sanity mode: a dynamics model that replays the true pose vectors of the capture.

Its one latent space is the frame index: z = t, the dynamics add 1, and decoding returns the
true pose of frame t. With it the filter's only uncertainty is the root diffusion, so tracking
error near zero shows that root integration, markers, likelihood and evaluation agree.
"""

from __future__ import annotations

import numpy as np

from gpdmgraph.motion.features import FeatureSpec


class TruthReplay:
    """A ``DynamicsModel`` whose poses are the capture's true pose vectors (T, D)."""

    def __init__(self, spec: FeatureSpec, poses: np.ndarray) -> None:
        poses = np.asarray(poses, dtype=float)
        if poses.ndim != 2 or poses.shape[1] != spec.dim:
            raise ValueError(f"poses must be (T, {spec.dim}), got {poses.shape}")
        self.spec = spec
        self.poses = poses

    @property
    def n_spaces(self) -> int:
        return 1

    @property
    def latent_dim(self) -> int:
        return 1

    def initial_particles(self, pose: np.ndarray, n: int, rng: np.random.Generator
                          ) -> tuple[np.ndarray, np.ndarray]:
        """Every particle at the frame whose pose is nearest the given one."""
        start = int(np.argmin(np.linalg.norm(self.poses - np.asarray(pose)[None], axis=1)))
        return np.zeros(n, dtype=np.int64), np.full((n, 1), float(start))

    def inter_transition(self, space: np.ndarray, z: np.ndarray, poses: np.ndarray,
                         rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return space, z, np.zeros((1, 1), dtype=np.int64)

    def intra_transition(self, space: np.ndarray, z: np.ndarray, rng: np.random.Generator
                         ) -> np.ndarray:
        return z + 1.0

    def decode(self, space: np.ndarray, z: np.ndarray) -> np.ndarray:
        index = np.clip(np.rint(z[:, 0]).astype(np.int64), 0, len(self.poses) - 1)
        return self.poses[index]

    def training_points(self) -> tuple[np.ndarray, np.ndarray]:
        """The capture's frames: one space, z = t for every frame t."""
        n = len(self.poses)
        return np.zeros(n, dtype=np.int64), np.arange(n, dtype=float)[:, None]
