"""``gpdmgraph experiment NAME``: the paper's experiments on the bundled protocols.

Each experiment is one ``add_<name>(subparsers)`` function that adds its sub-command (with
``--out DIR`` and ``--json``) and sets ``func``; ``EXPERIMENTS`` lists them. The result is one row
per protocol and method.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from gpdmgraph.cli.output import add_json_flag
from gpdmgraph.graph.reconstruction import PROTOCOLS, run_experiment


def add_reconstruction(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "reconstruction", help="one GPDM vs the GPDM graph: reconstruction error (Fig. 3, 4)",
        description="Learn one GPDM and the GPDM graph on each protocol's training motion "
                    "(walking, jogging, gesture at 60 Hz) and write a table of mean "
                    "reconstruction error (Eq. 9 and 15-marker mm; the graph's as a percentage "
                    "of one GPDM's) to DIR/reconstruction.md, with per-frame error curves "
                    "(reconstruction_errors.png) and frame-distance matrices with the "
                    "candidates marked (reconstruction_candidates.png).")
    parser.add_argument("--out", metavar="DIR", default="reconstruction",
                        help="folder for the table and pictures (default ./reconstruction)")
    parser.add_argument("--protocols", nargs="+", choices=PROTOCOLS, default=list(PROTOCOLS),
                        help="protocols to run (default all three)")
    add_json_flag(parser)
    parser.set_defaults(func=run_reconstruction)


def run_reconstruction(args: argparse.Namespace) -> dict:
    result = run_experiment(args.out, tuple(args.protocols))
    for row in result["rows"]:
        print(f"{row['protocol']:8s} {row['method']:6s} segments {row['segments']:2d}  "
              f"error {row['mean_error']:.5f} ({row['mean_error_mm']:6.2f} mm)  "
              f"{row['percent_of_gpdm']:5.1f}% of one GPDM  {row['seconds']:.1f} s",
              file=sys.stderr)
    return result


def add_tracking(subparsers: argparse._SubParsersAction) -> None:
    from gpdmgraph.track import experiment

    parser = subparsers.add_parser(
        "tracking", help="graph vs GPDM vs switching GPDM: tracking error (Table 3, Figs. 6, 7)",
        description="For each protocol x method x seed: render the test capture, train the "
                    "model from scratch, track with the particle filter, evaluate. Cells run in "
                    "parallel processes (or on a Dask cluster with --scheduler) and a finished "
                    "cell in DIR/cells is not recomputed. Writes DIR/table.md beside the "
                    "paper's Table 3, DIR/tracking_errors.png (Fig. 6) and "
                    "DIR/tracking_transitions.png (Fig. 7).")
    experiment.add_arguments(parser)
    add_json_flag(parser)
    parser.set_defaults(func=experiment.command)


EXPERIMENTS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (add_reconstruction,
                                                                         add_tracking)
"""Every experiment's ``add_<name>`` function."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "experiment", help="run the paper's experiments (reconstruction, tracking)",
        description="Run one of the paper's experiments on the bundled protocols of "
                    "ARCHITECTURE section 5 and write its table and pictures.")
    sub = parser.add_subparsers(dest="experiment", metavar="EXPERIMENT", required=True,
                                parser_class=type(parser))
    for add in EXPERIMENTS:
        add(sub)
