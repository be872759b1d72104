"""``gpdmgraph evaluate RUN``: the 15-marker tracking error of a run, per frame and overall."""

from __future__ import annotations

import argparse

from gpdmgraph.cli.common import load_run_file
from gpdmgraph.cli.output import add_json_flag
from gpdmgraph.track.evaluate import evaluate_run


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="15-marker error (mm) of a tracking run against its truth",
        description="Mean Euclidean distance over HumanEva's 15 markers between the run's "
                    "estimate and the capture's truth, per frame, with its mean and median.")
    parser.add_argument("run", metavar="RUN", help="RUN.run.npz or RUN.run.json")
    add_json_flag(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> dict:
    return evaluate_run(load_run_file(args.run)[1], args.run)
