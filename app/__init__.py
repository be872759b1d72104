"""The gpdmgraph app: a FastAPI backend and a viser 3D scene over tracking runs.

``app`` imports ``gpdmgraph``, never the reverse; the one bridge is ``gpdmgraph serve``
(``gpdmgraph/cli/serve.py``), which imports ``app`` inside its command function only.
"""
