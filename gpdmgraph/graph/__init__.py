"""The GPDM graph and its two baselines: learning, latent spaces, seeding, inter-transitions.

Modules by job: ``spaces`` (the K latent spaces every model shares), ``seeding`` (Eqs. 11-14),
``gpdm_graph`` (the graph's state-dependent inter-transitions), ``baselines`` (switching GPDM,
one GPDM, and which model a tracking method uses), ``learning`` (segmentation + candidates ->
a model), ``io`` (the model file).
"""

from gpdmgraph.graph.baselines import Model, SingleGPDM, SwitchingGPDM, dynamics_for
from gpdmgraph.graph.gpdm_graph import GPDMGraph
from gpdmgraph.graph.learning import METHODS, learn_graph, learn_model, learn_single
from gpdmgraph.graph.spaces import Candidates, LatentSpaces, TransitionSettings

__all__ = ["METHODS", "Candidates", "GPDMGraph", "LatentSpaces", "Model", "SingleGPDM",
           "SwitchingGPDM", "TransitionSettings", "dynamics_for", "learn_graph", "learn_model",
           "learn_single"]
