"""``gpdmgraph inspect MODEL``: what a model file holds (spaces, frames, candidates, links)."""

from __future__ import annotations

import argparse

from gpdmgraph.cli.output import add_json_flag
from gpdmgraph.cli.train import summary
from gpdmgraph.graph import GPDMGraph
from gpdmgraph.graph.io import load_model


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "inspect", help="print a model file's graph: spaces, frames, candidates, links",
        description="Load a .gpdmgraph.npz model file and print its method, latent spaces "
                    "(frames per space), segments as [sequence, first, last] (1-based, "
                    "inclusive), the inter-transition candidates as [sequence, frame, space] "
                    "and the segment-boundary links as [from space, to space].")
    parser.add_argument("model", metavar="MODEL", help="a .gpdmgraph.npz model file")
    add_json_flag(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict:
    model = load_model(args.model)
    info = summary(model)
    header = model.header_
    links = model.links.tolist() if isinstance(model, GPDMGraph) else []
    return {
        "model": str(args.model),
        "method": info["method"],
        "version": header["version"],
        "package_version": header.get("package_version"),
        "spaces": model.n_spaces,
        "latent_dim": model.latent_dim,
        "pose_dim": model.spec.dim,
        "frames_per_space": model.frames_per_space,
        "segments": info["segment_ranges"],
        "candidates": info["candidate_frames"],
        "candidates_per_space": [sum(c[2] == k for c in info["candidate_frames"])
                                 for k in range(model.n_spaces)],
        "links": links,
        "sources": header.get("info", {}).get("sources", []),
        "reconstruction_error_mm": header.get("info", {}).get("reconstruction_error_mm"),
    }
