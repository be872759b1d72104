"""The paper's two baselines on the same footing as the graph, and the method -> model choice.

* :class:`SwitchingGPDM`: the graph's spaces, a constant switching probability per frame (Chen
  et al. 2009, as the paper's baseline).
* :class:`SingleGPDM`: one GPDM on all training data, no inter-transitions.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gpdmgraph.errors import InputError
from gpdmgraph.graph.gpdm_graph import GPDMGraph
from gpdmgraph.graph.spaces import LatentSpaces


class SwitchingGPDM(LatentSpaces):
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


class SingleGPDM(LatentSpaces):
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

