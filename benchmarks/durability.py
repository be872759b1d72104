"""Annotations survive ``kill -9`` of the server, and concurrent writers all keep their writes.

Starts ``gpdmgraph serve RUN --data DIR`` as a real process over a tiny run, and

1. ``--cycles`` times: writes annotations through ``POST /api/annotations`` from 4 client
   threads for ``--seconds``, kills the server with SIGKILL in the middle of the writing,
   starts it again on the same data folder, and checks that every acknowledged annotation
   (a 201 answer) is there, unchanged;
2. writes ``--writers`` x ``--each`` annotations at once from as many threads and checks that
   every one is stored once.

    python benchmarks/durability.py [--cycles 3] [--seconds 3] [--writers 8] [--each 100]
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx2 as httpx
from small_runs import cli_run

RUN_ID = "r"


def make_run(data: Path) -> Path:
    cli_run(data / "b", data / "m.gpdmgraph.npz", data / "r", "1:12", "1:40", 3, 20)
    return data / "r.run.npz"


def free_port_pair() -> int:
    while True:
        with socket.socket() as a, socket.socket() as b:
            a.bind(("127.0.0.1", 0))
            try:
                b.bind(("127.0.0.1", a.getsockname()[1] + 1))
            except OSError:
                continue
            return a.getsockname()[1]


def start(data: Path, run: Path, port: int) -> subprocess.Popen:
    process = subprocess.Popen([sys.executable, "-m", "gpdmgraph.cli", "serve", str(run),
                                "--data", str(data), "--port", str(port)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/runs", timeout=1).status_code == 200:
                return process
        except httpx.HTTPError:
            time.sleep(0.1)
    process.kill()
    raise RuntimeError("the server did not start")


def writer(url: str, tag: str, acked: list, stop: threading.Event, limit: int | None = None):
    with httpx.Client(timeout=5) as client:
        i = 0
        while not stop.is_set() and (limit is None or i < limit):
            try:
                response = client.post(url, json={"run": RUN_ID, "frame": i % 12,
                                                  "label": tag, "note": str(i)})
            except httpx.HTTPError:
                return  # the server went away mid-request: not acknowledged
            if response.status_code == 201:
                acked.append(response.json())
            i += 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--writers", type=int, default=8)
    parser.add_argument("--each", type=int, default=100)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        run = make_run(data)
        port = free_port_pair()
        url = f"http://127.0.0.1:{port}/api/annotations"
        acked: list[dict] = []
        process = start(data, run, port)
        try:
            for cycle in range(args.cycles):
                stop = threading.Event()
                threads = [threading.Thread(target=writer, args=(url, f"c{cycle}w{w}", acked,
                                                                 stop)) for w in range(4)]
                for thread in threads:
                    thread.start()
                time.sleep(args.seconds)
                os.kill(process.pid, signal.SIGKILL)  # mid-write: the writers are still going
                process.wait()
                stop.set()
                for thread in threads:
                    thread.join()
                process = start(data, run, port)
            stored = {a["id"]: a for a in httpx.get(url, timeout=30).json()}
            lost = [a for a in acked if stored.get(a["id"]) != a]
            print(f"kill -9: {len(acked)} annotations acknowledged over {args.cycles} SIGKILL "
                  f"cycles, {len(lost)} lost or changed after restarts")

            before = len(stored)
            results: list[dict] = []
            stop = threading.Event()
            threads = [threading.Thread(target=writer, args=(url, f"w{w}", results, stop,
                                                             args.each))
                       for w in range(args.writers)]
            start_time = time.perf_counter()
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join()
            seconds = time.perf_counter() - start_time
            stored = httpx.get(url, timeout=30).json()
            ids = {a["id"] for a in stored}
            mine = [a for a in stored if a["label"].startswith("w") and a["id"] not in
                    {x["id"] for x in acked}]
            kept = all(a["id"] in ids for a in results)
            print(f"concurrent: {len(results)} of {args.writers * args.each} writes from "
                  f"{args.writers} clients acknowledged in {seconds:.1f} s; "
                  f"{len(mine)} stored, all acknowledged kept: {kept}; "
                  f"{len(stored) - before} new rows")
        finally:
            process.kill()
            process.wait()


if __name__ == "__main__":
    main()
