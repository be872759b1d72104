"""The paper's two baselines on the same footing as the graph, and the method -> model choice.

* :class:`SwitchingGPDM`: the graph's spaces, links and landing rule, a constant switching
  probability per frame (Chen et al. 2009, as the paper's baseline).
* :class:`SingleGPDM`: one GPDM on all training data, no inter-transitions.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gpdmgraph.errors import InputError
from gpdmgraph.graph.continuation import systematic_select
from gpdmgraph.graph.gpdm_graph import GPDMGraph
from gpdmgraph.graph.spaces import LatentSpaces


class SwitchingGPDM(LatentSpaces):
    """The switching baseline: the graph's spaces, links and landing rule; a constant switching
    probability (Chen et al. 2009, as the paper's baseline).

    At its space's last frame a particle goes on exactly as in the graph (through the link, or
    at a sequence's end to its best match elsewhere). Elsewhere each particle switches with
    probability ``switch_probability`` whatever its state (how many per space: that probability
    times the space's particle count, rounded, as in the graph) to a uniformly chosen other
    space (one that has a target with a future, see ``continuation.MIN_RUN``), landing on the
    frame there that best continues its motion (the graph's landing rule, over the whole space
    since no candidate says where), keeping its offset.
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

    def jump_probability(self, space: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(P,) the constant switching probability (0 with one space, or where no other space
        has a target), ``link_rate`` at a space's last frame."""
        space = np.asarray(space, dtype=np.int64)
        if self.n_spaces == 1:
            return np.zeros(len(space))
        cont = self.continuation
        g = cont.phase(space, np.atleast_2d(z))
        open_ = cont.open_spaces(g, space)
        return np.where(cont.end_target[g] >= 0, self.settings.link_rate,
                        np.where(open_.any(axis=1), self.settings.switch_probability, 0.0))

    def inter_transition(
        self, space: np.ndarray, z: np.ndarray, poses: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, cont = self.settings, self.continuation
        space = np.asarray(space, dtype=np.int64)
        z = np.asarray(z, dtype=float)
        new_space, new_z = space.copy(), z.copy()
        K = self.n_spaces
        counts = np.zeros((K, K), dtype=np.int64)
        if K == 1:
            return new_space, new_z, counts
        g = cont.phase(space, z)
        end = cont.end_target[g]
        at_end = end >= 0
        open_ = cont.open_spaces(g, space)
        leave_p = np.where(at_end, s.link_rate,
                           np.where(open_.any(axis=1), s.switch_probability, 0.0))
        leave = np.flatnonzero(systematic_select(space, leave_p, rng))
        if len(leave) == 0:
            return new_space, new_z, counts
        target = np.where(at_end[leave], end[leave],
                          cont.uniform_targets(g[leave], open_[leave], rng))
        dest, landed = self.jump(g[leave], target, space[leave], z[leave], ~at_end[leave], rng)
        new_space[leave], new_z[leave] = dest, landed
        np.add.at(counts, (space[leave], dest), 1)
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

