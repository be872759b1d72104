"""``gpdmgraph demo``: the README's main job on the bundled data."""

from __future__ import annotations

import argparse

from gpdmgraph import datasets
from gpdmgraph.cli.output import add_json_flag


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo", help="run the main job on the bundled walk",
        description="Load the bundled CMU walk and report what it holds.")
    add_json_flag(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict:
    walking = datasets.protocol("walking")
    train = walking.training_motions()
    test = walking.test_motion()
    return {
        "protocol": walking.name,
        "training_sequences": [m.source for m in train],
        "training_frames": sum(m.n_frames for m in train),
        "test_frames": test.n_frames,
        "fps": walking.fps,
    }
