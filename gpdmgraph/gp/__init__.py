"""Gaussian process dynamical models: kernels, MAP learning, prediction, files."""

from gpdmgraph.gp.gpdm import GPDM

__all__ = ["GPDM"]
