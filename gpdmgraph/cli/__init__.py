"""The ``gpdmgraph`` command: one subcommand per module in this package.

Each command module exposes ``register(subparsers)``; it adds its parser and sets
``func(args) -> dict | None``. A returned dict is the command's result: printed as one JSON
object with ``--json``, else as readable lines. Bad input (:class:`InputError`) prints one line
on stderr and exits with status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from gpdmgraph import __version__
from gpdmgraph.cli.output import emit
from gpdmgraph.errors import InputError

COMMAND_MODULES = (
    "info",
    "render",
    "train",
    "inspect",
    "track",
    "evaluate",
    "experiment",
    "serve",
    "demo",
)


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line, as the rest of the CLI does."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    """The full parser, with every command module that is present registered."""
    parser = _Parser(
        prog="gpdmgraph",
        description=(
            "Track a person's 3D motion in monocular video with a graph of Gaussian process "
            "dynamical models (Xu, Takagi and Sakazawa), and inspect it in a browser app."
        ),
        epilog="Run 'gpdmgraph COMMAND --help' for the options of one command.",
    )
    parser.add_argument("--version", action="version", version=f"gpdmgraph {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"gpdmgraph.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"gpdmgraph.cli.{name}":
                raise
            continue
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        result = args.func(args)
    except InputError as exc:
        print(f"gpdmgraph {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"gpdmgraph {args.command}: interrupted", file=sys.stderr)
        return 130
    if result is not None:
        emit(result, as_json=getattr(args, "json", False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
