"""``gpdmgraph train MOCAP... --method gpdm|graph --out MODEL``: learn a model from mocap.

Each mocap file is its own training sequence (``--frames`` applies to each). A method is one
function in ``METHODS`` taking the motions, their feature spec and the arguments and returning
the model's arrays plus its result entries; this module writes the file and prints the result.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from gpdmgraph.cli.common import add_mocap_options, load_mocap
from gpdmgraph.cli.output import add_json_flag, progress_callback
from gpdmgraph.gp import GPDM
from gpdmgraph.gp.io import header_array, write_npz
from gpdmgraph.motion import Motion
from gpdmgraph.motion.features import FeatureSpec

MODEL_FORMAT = "gpdmgraph.model"
MODEL_VERSION = 1

Method = Callable[[list[Motion], FeatureSpec, argparse.Namespace],
                  tuple[dict[str, np.ndarray], dict]]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "train", help="learn a GPDM (or a GPDM graph) from motion capture",
        description="Learn a model from one or more mocap files (each its own training "
                    "sequence) and write it to an npz model file.")
    parser.add_argument("mocap", metavar="MOCAP", nargs="+",
                        help=".amc or .bvh files, or bundled names (e.g. 07_01 07_02)")
    add_mocap_options(parser, fps_default=60.0)
    parser.add_argument("--method", choices=sorted(METHODS), required=True,
                        help="gpdm: one GPDM on all the training data")
    parser.add_argument("--latent-dim", type=int, default=3, help="latent dimension d")
    parser.add_argument("--balanced", action="store_true", help="balanced GPDM (lambda = D/d)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the fit")
    parser.add_argument("--out", required=True, metavar="MODEL", help="model file to write (.npz)")
    add_json_flag(parser)
    parser.set_defaults(func=run)


def marker_error_mm(spec: FeatureSpec, motions: list[Motion], truth: list[np.ndarray],
                    estimate: np.ndarray) -> float:
    """Mean 15-marker error (mm) of stacked estimated pose vectors, each sequence decoded on
    its own true global root."""
    errors, start = [], 0
    for motion, X in zip(motions, truth, strict=True):
        ground, heading = spec.integrate_root(X, spec.root_start(motion))
        est = estimate[start:start + len(X)]
        diff = spec.markers(X, ground, heading) - spec.markers(est, ground, heading)
        errors.append(np.linalg.norm(diff, axis=2).mean(axis=1))
        start += len(X)
    return float(np.concatenate(errors).mean())


def train_gpdm(motions: list[Motion], spec: FeatureSpec,
               args: argparse.Namespace) -> tuple[dict[str, np.ndarray], dict]:
    """One GPDM on all the sequences."""
    seqs = [spec.encode(m) for m in motions]
    model = GPDM(latent_dim=args.latent_dim, balanced=args.balanced, seed=args.seed)
    update, close = progress_callback(model.max_iter * model.n_rounds, "GPDM fit")
    model.callback = lambda done, _total: update(done)
    try:
        model.fit(seqs)
    finally:
        close()
    model.callback = None
    bounds = np.cumsum([0] + [len(s) for s in seqs])
    segments = np.stack([np.arange(len(seqs)), bounds[:-1], bounds[1:]], axis=1)
    arrays = {**model.to_arrays("gpdm0_"), "segments": segments.astype(np.int64)}
    result = {
        "segments": len(seqs),
        "candidates": 0,
        "objective": round(model.objective_, 3),
        "iterations": model.n_iter_,
        "fit_seconds": round(model.fit_seconds_, 3),
        "reconstruction_error_mm": round(marker_error_mm(spec, motions, seqs,
                                                         model.reconstruct()), 3),
    }
    return arrays, result


METHODS: dict[str, Method] = {"gpdm": train_gpdm}
"""--method name -> training function."""


def run(args: argparse.Namespace) -> dict:
    start = time.perf_counter()
    motions = [load_mocap(m, args) for m in args.mocap]
    spec = FeatureSpec.fit(motions)
    arrays, result = METHODS[args.method](motions, spec, args)
    header = {"format": MODEL_FORMAT, "version": MODEL_VERSION, "method": args.method,
              "sources": [m.source for m in motions], "fps": motions[0].fps}
    write_npz(args.out, {"header": header_array(header), **spec.to_arrays(), **arrays})
    return {"method": args.method, "frames": sum(m.n_frames for m in motions), **result,
            "seconds": round(time.perf_counter() - start, 3), "model": str(args.out)}
