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
from gpdmgraph.errors import InputError
from gpdmgraph.experiments import tracking
from gpdmgraph.experiments.reconstruction import PROTOCOLS, run_experiment
from gpdmgraph.track.settings import FilterSettings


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
        description="For each protocol x seed: render the test capture once, train the models "
                    "from scratch with the seed, and track the render with each method and the "
                    "same seed, so that methods pair up seed by seed. Cells run on Dask (a "
                    "LocalCluster here, or --scheduler ADDRESS); a finished result in DIR/cells "
                    "is not recomputed. Writes DIR/table.md (Table 3 beside the paper's: mean, "
                    "median, 95 % bootstrap interval, failure rate, the graph's paired "
                    "difference against each baseline; the generalisation protocols in a second "
                    "table), DIR/tracking_errors.png (Fig. 6) and DIR/tracking_transitions.png "
                    "(Fig. 7). The default run (5 protocols x 10 seeds x 3 methods) took 10 "
                    "minutes on a 2-core machine idle and 27 under load; see the README.")
    add_tracking_arguments(parser)
    add_json_flag(parser)
    parser.set_defaults(func=run_tracking)


def add_tracking_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``gpdmgraph experiment tracking`` (run by gpdmgraph.experiments.tracking)."""
    parser.add_argument("--seeds", type=int, default=tracking.SEEDS,
                        help=f"seeds per protocol, 0..N-1 (default {tracking.SEEDS})")
    parser.add_argument("--particles", type=int, default=1000, help="particles (default 1000)")
    parser.add_argument("--protocols", nargs="+", choices=tracking.PROTOCOLS,
                        default=list(tracking.PROTOCOLS),
                        help="protocols (default all: walking, jogging, gesture and the "
                             "generalisation ones walking_across_takes, gesture_new_moves)")
    parser.add_argument("--methods", nargs="+", choices=tracking.METHODS,
                        default=list(tracking.METHODS), help="methods (default all three)")
    parser.add_argument("--mixture", nargs=2, type=float, metavar=("FLOOR", "SWITCH"),
                        help="track every method with mixture resampling (gpdmgraph track "
                             "--mixture --mixture-floor FLOOR --mixture-switch SWITCH; the "
                             "README measured 0.02 0.05); default: off. A results folder "
                             "holds one filter's runs")
    parser.add_argument("--likelihood-scale", type=float, metavar="S",
                        help="temper the likelihood by S while the body is tracked (gpdmgraph "
                             "track --likelihood-scale; default: the filter's "
                             f"{FilterSettings().likelihood_scale}, 1 is the paper's filter)")
    parser.add_argument("--jump-floor", type=float, default=0.0, metavar="P",
                        help="train the graphs with this smallest leaving probability "
                             "(gpdmgraph train --jump-floor; the README measured 0.1); default "
                             "0, the paper's graph. The switching GPDM and one GPDM are not "
                             "changed by it")
    parser.add_argument("--out", default="experiments/tracking", metavar="DIR",
                        help="results folder (default ./experiments/tracking); finished "
                             "results there are not recomputed")
    parser.add_argument("--workers", type=int,
                        help="worker processes of the local Dask cluster (default: one per "
                             "core, at most one per cell)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run the cells on the Dask cluster of this scheduler (e.g. "
                             "tcp://10.0.0.5:8786) instead of a local one")


def run_tracking(args: argparse.Namespace) -> dict:
    """Run ``gpdmgraph experiment tracking`` and return its result (one row per protocol and
    method, the Markdown tables, the figure paths and the wall time)."""
    import time

    from gpdmgraph.cli.output import progress_callback

    mixture = tuple(args.mixture) if args.mixture else None
    if mixture is not None and not all(0.0 <= v <= 1.0 for v in mixture):
        raise InputError(f"--mixture FLOOR SWITCH must lie in [0, 1], got {args.mixture}")
    scale = args.likelihood_scale
    if not 0.0 <= args.jump_floor <= 1.0:  # also refuses NaN
        raise InputError(f"--jump-floor must be a probability in [0, 1], not {args.jump_floor:g}")
    start = time.perf_counter()
    todo = tracking.cells(args.protocols, args.seeds)
    update, close = progress_callback(len(todo) * len(args.methods), "runs")
    finished = []
    try:
        tracking.run_cells(todo, args.out, args.particles, args.methods, args.workers,
                           args.scheduler,
                           on_done=lambda r: (finished.append(r), update(len(finished))),
                           mixture=mixture, likelihood_scale=scale,
                           jump_floor=args.jump_floor)
    finally:
        close()
    result = tracking.report(args.out)
    result["seconds"] = round(time.perf_counter() - start, 1)
    print(result["table"], file=sys.stderr)
    print(f"{len(finished)} runs in {result['seconds']:.0f} s", file=sys.stderr)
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
