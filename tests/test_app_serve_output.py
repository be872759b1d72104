"""What ``gpdmgraph serve`` prints, as a new user sees it in a terminal: one line on stdout with
the two addresses to open, the rest on stderr. viser printed a box of its own addresses (its
HTTP and websocket URLs, the scene's port only) on stdout before the app's line, whatever
``verbose`` said, and "(viser) Server stopped" when it stopped; with ``gpdmgraph demo --json``
the box followed the JSON object on stdout. A real process, stopped with Ctrl-C (SIGINT)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx2 as httpx
import pytest
from app_fixtures import RUN_ID, free_port, make_data


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    return make_data(tmp_path_factory.mktemp("serve") / "data")


def _serve(data: Path, attempts: int = 5) -> tuple[subprocess.Popen, int, str]:
    """``gpdmgraph serve`` on a free port (and the next): the process, its port and the first
    line it printed; chosen again when another test run took a port meanwhile."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "COLUMNS": "100"}
    for _ in range(attempts):
        port = free_port()
        if port >= 65535:
            continue
        process = subprocess.Popen(
            [sys.executable, "-m", "gpdmgraph.cli", "serve", "--data", str(data), "--port",
             str(port), str(data / "runs/r.run.npz")],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        first = process.stdout.readline()
        if first or process.poll() is None:
            return process, port, first
        err = process.stderr.read()
        if "--port" not in err:
            raise AssertionError(f"serve did not start: {err}")
    raise AssertionError("no free pair of ports")


def _interrupt(process: subprocess.Popen) -> tuple[str, str]:
    """Ctrl-C (SIGINT) to a running command: what it printed, stdout and stderr."""
    process.send_signal(signal.SIGINT)
    try:
        return process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.communicate()


def test_serve_prints_one_line_on_stdout_and_stops_quietly(data: Path) -> None:
    process, port, first = _serve(data)
    try:
        assert first == (f"gpdmgraph app: open http://127.0.0.1:{port}/  (3D scene: "
                         f"http://127.0.0.1:{port + 1}/)\n"), first
        runs = httpx.get(f"http://127.0.0.1:{port}/api/runs", timeout=30).json()
        assert [r["id"] for r in runs] == [RUN_ID]
        assert httpx.get(f"http://127.0.0.1:{port + 1}/", timeout=30).status_code == 200
    finally:
        out, err = _interrupt(process)
    assert out == "", f"more on stdout after the app's line: {out!r}"
    assert "viser" not in err and "Websocket" not in err, err
    assert "press Ctrl-C to stop" in err
    assert "Traceback" not in err, err


def test_the_server_in_process_prints_nothing_on_stdout(data: Path, capfd) -> None:
    from app_fixtures import start_server

    started = time.monotonic()
    server = start_server(data)
    server.stop()
    out, _ = capfd.readouterr()
    assert out == "", out
    assert time.monotonic() - started < 60


def test_demo_json_prints_one_json_object_on_stdout(tmp_path: Path) -> None:
    """``gpdmgraph demo --json`` (learn, track, then serve): stdout is the result object alone,
    the addresses to open go to stderr; the app's line followed the object on stdout."""
    import json

    env = {**os.environ, "PYTHONUNBUFFERED": "1", "COLUMNS": "100"}
    port = free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "gpdmgraph.cli", "demo", "--json", "--data",
         str(tmp_path / "data"), "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and process.poll() is None:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/api/runs", timeout=5).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(1.0)
        assert process.poll() is None, process.stderr.read()
    finally:
        out, err = _interrupt(process)
    result = json.loads(out)  # the whole of stdout is one object
    assert result["run"].endswith("walking-graph.run.npz") and result["mean_error_mm"] > 0
    assert f"gpdmgraph app: open http://127.0.0.1:{port}/" in err
    assert "Traceback" not in err, err
