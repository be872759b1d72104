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
from gpdmgraph.experiments import tracking
from gpdmgraph.experiments.reconstruction import PROTOCOLS, run_experiment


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
    parser = subparsers.add_parser(
        "tracking", help="graph vs GPDM vs switching GPDM: tracking error (Table 3, Figs. 6, 7)",
        description="For each protocol x method x seed: render the test capture, train the "
                    "model from scratch, track with the particle filter, evaluate. Cells run in "
                    "parallel processes (or on a Dask cluster with --scheduler) and a finished "
                    "cell in DIR/cells is not recomputed. Writes DIR/table.md beside the "
                    "paper's Table 3, DIR/tracking_errors.png (Fig. 6) and "
                    "DIR/tracking_transitions.png (Fig. 7).")
    add_tracking_arguments(parser)
    add_json_flag(parser)
    parser.set_defaults(func=run_tracking)


def add_tracking_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``gpdmgraph experiment tracking`` (run by gpdmgraph.experiments.tracking)."""
    parser.add_argument("--seeds", type=int, default=3, help="seeds per cell (default 3)")
    parser.add_argument("--particles", type=int, default=1000, help="particles (default 1000)")
    parser.add_argument("--protocols", nargs="+", choices=tracking.PROTOCOLS,
                        default=list(tracking.PROTOCOLS))
    parser.add_argument("--methods", nargs="+", choices=tracking.METHODS,
                        default=list(tracking.METHODS))
    parser.add_argument("--out", default="experiments/tracking", metavar="DIR",
                        help="results folder; finished cells there are not recomputed")
    parser.add_argument("--workers", type=int, help="parallel processes (default: CPU count)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run the cells on this Dask distributed scheduler instead")


def run_tracking(args: argparse.Namespace) -> dict:
    """Run ``gpdmgraph experiment tracking`` and return its result (one row per protocol and
    method, the Markdown table and the figure paths)."""
    from gpdmgraph.cli.output import progress_callback

    todo = tracking.cells(args.protocols, args.methods, args.seeds)
    update, close = progress_callback(len(todo), "cells")
    finished = []
    try:
        tracking.run_cells(todo, args.out, args.particles, args.workers, args.scheduler,
                  on_done=lambda r: (finished.append(r), update(len(finished))))
    finally:
        close()
    result = tracking.report(args.out)
    print(result["table"], file=sys.stderr)
    return result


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
