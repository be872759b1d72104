"""``gpdmgraph serve [RUN ...]``: the browser app (FastAPI + viser) over runs in a data folder.

The dependency arrow is ``app -> gpdmgraph``: nothing in gpdmgraph imports ``app`` at module
level. This command is the one allowed bridge; it imports ``app`` lazily inside :func:`run`, so
the library and every other command work without the app's web dependencies being loaded.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TextIO

from gpdmgraph.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "serve", help="open runs in the browser app (3D scene, REST API, annotations)",
        description="Start the REST API and pages (FastAPI) and the 3D scene (viser, on PORT+1) "
                    "in one process and print the URL to open. With no RUN, opens the bundled "
                    "demo (trained, rendered and tracked on first use, with progress shown).")
    parser.add_argument("runs", nargs="*", metavar="RUN", help="run files (*.run.npz) to open")
    parser.add_argument("--data", default="gpdmgraph-data", metavar="DIR",
                        help="data folder: runs, models, bundles, annotations.sqlite "
                             "(default ./gpdmgraph-data)")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8000, help="HTTP port (default 8000; the "
                                                               "3D scene uses PORT+1)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> None:
    """``gpdmgraph serve``: the app's addresses on stdout, the rest on stderr."""
    serve(args.runs, args.data, args.host, args.port, sys.stdout)


def serve(run_paths: list[str], data_dir: str, host: str, port: int, say: TextIO) -> None:
    """Serve the runs of a data folder until Ctrl-C; the line with the addresses to open goes
    to ``say`` (stderr after ``gpdmgraph demo --json``, whose stdout is one JSON object)."""
    from app.pipeline import make_demo
    from app.server import AppServer
    from gpdmgraph.cli.common import load_run_file
    from gpdmgraph.cli.output import stage_progress

    data = Path(data_dir)
    check_data_folder(data)
    runs = [load_run_file(p)[0] for p in run_paths]  # a run that cannot be read starts nothing
    check_serve_address(host, port)
    if not runs and not any(data.rglob("*.run.npz")):
        report, close = stage_progress("making the demo")
        try:
            make_demo(data.resolve(), report)
        finally:
            close()
    server = AppServer(data, runs, host=host, port=port).start()
    print(f"gpdmgraph app: open {server.url}  (3D scene: {server.scene_url})", file=say,
          flush=True)
    if host in ("0.0.0.0", "::"):  # no browser opens 0.0.0.0 from another machine
        print(f"bound to every interface: open it at this machine's address on port "
              f"{port} (here: http://127.0.0.1:{port}/)", file=sys.stderr, flush=True)
    print("press Ctrl-C to stop", file=sys.stderr, flush=True)
    try:
        server.wait()
    finally:
        server.stop()


def check_data_folder(data: Path) -> None:
    """``--data`` is a folder (made when missing), not a file."""
    if data.exists() and not data.is_dir():
        raise InputError("--data names a file; give a folder", data)
    try:
        data.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--data cannot be made ({exc.strerror})", data) from None


def check_serve_address(host: str, port: int) -> None:
    """``--host`` resolves (within seconds) and PORT and PORT+1 are free on it."""
    from app.server import check_address

    check_address(host, (port, port + 1))
