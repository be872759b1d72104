"""``gpdmgraph train MOCAP... --method graph|gpdm --out MODEL``: learn and save a model file.

Each mocap file is its own training sequence (``--frames`` applies to each); the feature spec is
fitted on all of them. A method is one function in ``METHODS`` taking the training pose
sequences, the spec and the arguments and returning the model; this module writes the model file
(``gpdmgraph.graph.io``, the same format for both methods) and prints the result.

* ``graph``: Table 1 segmentation into GPDMs plus short-term PCA inter-transition candidates;
* ``gpdm``: one GPDM on all the training data (K = 1).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from gpdmgraph.cli.common import add_mocap_options, load_mocap
from gpdmgraph.cli.output import add_json_flag, add_overwrite_flag, progress_callback
from gpdmgraph.errors import InputError
from gpdmgraph.gp import GPDM
from gpdmgraph.graph import GPDMGraph, Model, learn_graph, learn_single
from gpdmgraph.graph.candidates import CandidateSettings
from gpdmgraph.graph.io import SUFFIX, save_model
from gpdmgraph.graph.segment import SegmentSettings
from gpdmgraph.graph.spaces import TransitionSettings
from gpdmgraph.motion.features import FeatureSpec

Method = Callable[[list[np.ndarray], FeatureSpec, argparse.Namespace], tuple[Model, dict]]
"""(training sequences, spec, arguments) -> (model, extra result entries)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    seg, cand, moves = SegmentSettings(), CandidateSettings(), TransitionSettings()
    parser = subparsers.add_parser(
        "train", help="learn a GPDM graph (or one GPDM) from motion capture",
        description="Learn a model from one or more mocap files (each its own training "
                    "sequence; bundled short names such as 07_01 work too) and write a "
                    f"{SUFFIX} model file. --method graph: Table 1 segmentation into GPDMs "
                    "plus short-term PCA inter-transition candidates; --method gpdm: one GPDM "
                    "on all the training data.")
    parser.add_argument("mocap", metavar="MOCAP", nargs="+",
                        help=".amc or .bvh files, or bundled names (e.g. 07_01 07_02)")
    add_mocap_options(parser, fps_default=60.0)
    parser.add_argument("--method", choices=sorted(METHODS), required=True,
                        help="graph: the GPDM graph; gpdm: one GPDM on all the training data")
    parser.add_argument("--latent-dim", type=int, default=3,
                        help="latent dimension d of each GPDM (default 3)")
    parser.add_argument("--balanced", action="store_true", help="balanced GPDM (lambda = D/d)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the fit (default 0)")
    parser.add_argument("--clip", type=int, default=seg.clip,
                        help=f"graph: frames per segmentation clip (default {seg.clip})")
    parser.add_argument("--threshold", type=float, default=seg.threshold,
                        help="graph: Eq. 9 reconstruction-error threshold of the segmentation "
                             f"(default {seg.threshold:g}; see gpdmgraph.graph.segment)")
    parser.add_argument("--window", type=int, default=cand.window,
                        help=f"graph: short-term PCA window in frames (default {cand.window})")
    parser.add_argument("--min-separation", type=int, default=cand.min_separation,
                        help="graph: frames each side a candidate peak/valley must dominate "
                             f"(default {cand.min_separation})")
    parser.add_argument("--jump-floor", type=float, default=moves.jump_floor, metavar="P",
                        help="graph: each frame a particle leaves its space with at least this "
                             "probability, to a random space's best continuation, as the "
                             f"switching GPDM does (default {moves.jump_floor:g}: the paper's "
                             "graph, candidates and links only; 0.1 tracked walking and gesture "
                             "better, see the README)")
    parser.add_argument("--iterations", type=int, default=None,
                        help=f"L-BFGS iterations per round (default {seg.max_iter} per segment "
                             "for graph, 100 for gpdm)")
    parser.add_argument("--out", required=True, metavar="MODEL",
                        help=f"model file to write (conventionally *{SUFFIX}); missing folders "
                             "above it are made (and said so)")
    add_overwrite_flag(parser, "a model file")
    add_json_flag(parser)
    parser.set_defaults(func=run)


def train_graph(seqs: list[np.ndarray], spec: FeatureSpec,
                args: argparse.Namespace) -> tuple[Model, dict]:
    """The GPDM graph: segmentation, one GPDM per segment, candidates."""
    seg = SegmentSettings(clip=args.clip, threshold=args.threshold, latent_dim=args.latent_dim,
                          balanced=args.balanced, seed=args.seed,
                          max_iter=args.iterations or SegmentSettings.max_iter)
    update, close = progress_callback(sum(len(s) for s in seqs), "segment")
    try:
        graph = learn_graph(spec, seqs, seg, CandidateSettings(args.window, args.min_separation),
                            replace(TransitionSettings(), jump_floor=args.jump_floor),
                            callback=lambda done, _total: update(done))
    finally:
        close()
    return graph, {}


def train_gpdm(seqs: list[np.ndarray], spec: FeatureSpec,
               args: argparse.Namespace) -> tuple[Model, dict]:
    """One GPDM on all the sequences."""
    gpdm = GPDM(latent_dim=args.latent_dim, balanced=args.balanced, seed=args.seed,
                max_iter=args.iterations or 100)
    update, close = progress_callback(gpdm.max_iter * gpdm.n_rounds, "GPDM fit")
    gpdm.callback = lambda done, _total: update(done)
    try:
        model = learn_single(spec, seqs, gpdm)
    finally:
        close()
    gpdm.callback = None
    return model, {"objective": round(gpdm.objective_, 3), "iterations": gpdm.n_iter_,
                   "fit_seconds": round(gpdm.fit_seconds_, 3)}


METHODS: dict[str, Method] = {"gpdm": train_gpdm, "graph": train_graph}
"""--method name -> training function."""


def run(args: argparse.Namespace) -> dict:
    if args.clip < 2 or args.window < 3 or args.min_separation < 1 or args.threshold <= 0:
        raise InputError("--clip must be >= 2, --window >= 3, --min-separation >= 1 and "
                         "--threshold > 0")
    if (args.iterations is not None and args.iterations < 1) or args.latent_dim < 1:
        raise InputError("--iterations and --latent-dim must be at least 1")
    if not 0.0 <= args.jump_floor <= 1.0:  # also refuses NaN
        raise InputError(f"--jump-floor must be a probability in [0, 1], not {args.jump_floor:g}")
    motions = [load_mocap(m, args) for m in args.mocap]
    check_distinct(args.mocap, [m.source for m in motions])
    spec = FeatureSpec.fit(motions)
    seqs = [spec.encode(m) for m in motions]
    start = time.perf_counter()
    model, extra = METHODS[args.method](seqs, spec, args)
    seconds = time.perf_counter() - start
    error = float(np.mean(model.reconstruction_errors()))
    error_mm = float(np.mean(model.reconstruction_error_mm()))
    frames = sum(len(s) for s in seqs)
    info = {"sources": [m.source for m in motions], "fps": spec.fps, "frames": frames,
            "seconds": seconds, "reconstruction_error": error,
            "reconstruction_error_mm": error_mm}
    path = save_model(model, args.out, info)
    result = {**summary(model), **extra, "frames": frames, "seconds": round(seconds, 3),
              "reconstruction_error": round(error, 6),
              "reconstruction_error_mm": round(error_mm, 3), "model": str(path)}
    print(f"learned {result['segments']} segment(s) and {result['candidates']} candidate(s) "
          f"from {frames} frames in {seconds:.1f} s -> {path}", file=sys.stderr)
    return result


def check_distinct(names: list[str], sources: list[str]) -> None:
    """Each take once: ``07_01 walk`` (an alias) or a file given twice would learn the same
    frames twice (--frames applies to every one), a model of other segments, silently."""
    seen: dict[str, str] = {}
    for name, source in zip(names, sources, strict=True):
        key = str(Path(source).resolve())
        if key in seen:
            raise InputError(f"{seen[key]} and {name} are the same take ({source}); give each "
                             "take once")
        seen[key] = name


def summary(model: Model) -> dict:
    """Method, segments (count, and ranges as [sequence, first, last], 1-based inclusive) and
    candidates (count, and [sequence, frame, space] each, 1-based frames and sequences)."""
    ranges = [[s.sequence + 1, s.first + 1, s.last + 1] for s in model.segments]
    frames: list[list[int]] = []
    if isinstance(model, GPDMGraph):
        c = model.candidates
        frames = [[model.segments[k].sequence + 1, int(f) + 1, int(k)]
                  for k, f in zip(c.space, c.frame, strict=True)]
    return {"method": model.method, "segments": len(ranges), "segment_ranges": ranges,
            "candidates": len(frames), "candidate_frames": frames}
