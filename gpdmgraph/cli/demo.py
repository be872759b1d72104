"""``gpdmgraph demo``: the README's main job — learn, render, track, report, open the app."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from gpdmgraph import datasets
from gpdmgraph.cli.output import add_json_flag, emit, stage_progress

if TYPE_CHECKING:  # the demo's imports (learning, tracking) wait until it runs
    from gpdmgraph.demo import DemoResult


def clip_text(clip: datasets.Clip) -> str:
    """A protocol's clip as the help says it: ``07_05 frames 139-258`` (or the whole take)."""
    return clip.name if clip.frames is None else f"{clip.name} frames {clip.frames[0]}-" \
        f"{clip.frames[1]}"


def describe() -> str:
    """The demo's description, from the walking protocol it runs (so it cannot go stale)."""
    walking = datasets.protocol("walking")
    train = [clip_text(c) for c in walking.train]
    takes = ", ".join(train[:-1]) + " and " + train[-1] if len(train) > 1 else train[0]
    return (f"The main job on the bundled data: learn a GPDM graph on the walking protocol's "
            f"training takes ({takes}, CMU, at {walking.fps:g} Hz), render the monocular test "
            f"capture of the held-back {clip_text(walking.test)}, track it with the "
            "latent-space particle filter, print the 15-marker error, then open the browser app "
            "on the run. What exists in DATA/demo is reused (the model and the capture as "
            "first made; the run is tracked again).")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo", help="learn a GPDM graph on the bundled walk, track its video, open the app",
        description=describe())
    parser.add_argument("--data", default="gpdmgraph-data", metavar="DIR",
                        help="data folder of the app; the demo writes DIR/demo "
                             "(default ./gpdmgraph-data)")
    parser.add_argument("--particles", type=int, default=1000, help="particles (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--no-serve", action="store_true",
                        help="only make the demo and print the result; do not open the app")
    parser.add_argument("--host", default="127.0.0.1", help="app address (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8000, help="app HTTP port (default 8000)")
    add_json_flag(parser)
    parser.set_defaults(func=run)


def demo_summary(result: DemoResult) -> dict:
    """What ``gpdmgraph demo`` prints: the files, the model's size, the speeds and the error;
    ``train_seconds`` is null and ``reused`` says so when the model in DATA/demo was used (it
    said 0.0 seconds, as if learning had taken no time)."""
    return {
        "model": str(result.model), "bundle": str(result.bundle), "run": str(result.run),
        "segments": result.segments, "candidates": result.candidates,
        "train_seconds": None if result.train_seconds is None else round(result.train_seconds, 2),
        "reused": list(result.reused), "track_fps": round(result.track_fps, 2),
        "mean_error_mm": round(result.mean_error_mm, 2),
    }


def run(args: argparse.Namespace) -> dict | None:
    from gpdmgraph.cli.serve import check_data_folder, check_serve_address
    from gpdmgraph.demo import make_demo

    check_data_folder(Path(args.data))
    if not args.no_serve:  # a bad address is found before the minutes of training
        check_serve_address(args.host, args.port)
    report, close = stage_progress("demo")
    try:
        result = make_demo(Path(args.data) / "demo", particles=args.particles, seed=args.seed,
                           progress=report)
    finally:
        close()
    summary = demo_summary(result)
    if args.no_serve:
        return summary
    emit(summary, as_json=args.json)
    from gpdmgraph.cli import serve

    serve.serve([str(result.run)], args.data, args.host, args.port,
                sys.stderr if args.json else sys.stdout)
    return None
