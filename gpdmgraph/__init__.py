"""gpdmgraph: monocular 3D human motion tracking with a graph of GPDMs."""

__version__ = "0.1.0"
