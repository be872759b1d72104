"""The ``gpdmgraph`` command: one subcommand per module in this package.

Each command module exposes ``register(subparsers)``; it adds its parser and sets
``func(args) -> dict | None``. A returned dict is the command's result: printed as one JSON
object with ``--json``, else as readable lines. Bad input (:class:`InputError`) prints one line
on stderr and exits with status 2, never a traceback. Folders above ``--out`` that do not exist
are made (one line on stderr says so) and removed again when the command fails.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from gpdmgraph import __version__
from gpdmgraph.cli.checks import OUTPUT_KINDS, check_arguments, make_folders, remove_empty
from gpdmgraph.cli.output import emit
from gpdmgraph.errors import InputError

PIPE_CLOSED = 141
"""Exit status when stdout was closed before the result was written (128 + SIGPIPE, as a
program killed by the signal reports)."""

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
        print(f"{self.prog}: error: {message} (see '{self.prog} --help')", file=sys.stderr)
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
    try:
        args, extras = parser.parse_known_args(argv)
        if extras:  # named by the command they were given to, with its help
            command_parser(parser, args).error(f"unrecognized arguments: {' '.join(extras)}")
    except SystemExit as exc:  # --help, --version, or a malformed command line (one line)
        return exc.code if isinstance(exc.code, int) else 2
    if args.command is None:
        parser.print_help()
        return 2
    made: list = []
    status = 0
    try:
        made = make_folders(check_arguments(args))
        result = args.func(args)
        if result is not None and not printed(result, as_json=getattr(args, "json", False)):
            status = PIPE_CLOSED
    except InputError as exc:
        remove_empty(made)
        print(f"gpdmgraph {args.command}: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        remove_empty(made)
        print(f"gpdmgraph {args.command}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        remove_empty(made)
        problem = output_problem(args, exc)
        if problem is None:
            raise
        print(f"gpdmgraph {args.command}: error: {one_line(problem)}", file=sys.stderr)
        return 2
    except BaseException:
        remove_empty(made)
        raise
    if made:
        print(f"gpdmgraph {args.command}: made folder {made[0]} for --out (it did not exist)",
              file=sys.stderr)
    return status


def printed(result: dict, as_json: bool) -> bool:
    """Print a command's result on stdout (:func:`emit`); False when the reader closed stdout
    before it was all written (``gpdmgraph inspect MODEL | head -3``; a BrokenPipeError
    traceback before). stdout then goes to /dev/null, so Python's own flush at exit does not
    fail again."""
    try:
        emit(result, as_json=as_json)
        sys.stdout.flush()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return False
    return True


def command_parser(parser: argparse.ArgumentParser,
                   args: argparse.Namespace) -> argparse.ArgumentParser:
    """The innermost (sub)command's parser of a parsed command line (``experiment tracking``'s
    for ``gpdmgraph experiment tracking ...``), so its errors point to that command's help."""
    for dest in ("command", "experiment"):
        actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        name = getattr(args, dest, None)
        if not actions or name not in actions[0].choices:
            break
        parser = actions[0].choices[name]
    return parser


def output_problem(args: argparse.Namespace, exc: OSError) -> str | None:
    """The one-line error of an OSError writing ``--out`` (a read-only or full disk, a folder
    the system refuses to make), or None when the error is not about ``--out``'s folder."""
    out = getattr(args, "out", None)
    if not isinstance(out, str) or exc.filename is None:
        return None
    out_path, failed = Path(out).absolute(), Path(exc.filename).absolute()
    if OUTPUT_KINDS.get(args.command) == "folder":
        ours = failed == out_path or out_path in failed.parents
    else:  # the file, or the temporary file beside it that is renamed to it
        ours = failed.parent == out_path.parent
    if not ours:
        return None
    return f"--out cannot be written: {failed}: {exc.strerror or exc}"


def one_line(message: str) -> str:
    """An error message on one line (newlines in file names or nested messages escaped)."""
    return message.replace("\r", "\\r").replace("\n", "\\n")


if __name__ == "__main__":
    sys.exit(main())
