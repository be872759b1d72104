"""Frame requests per second with 2000 unrelated files in the data folder vs an empty one.

Issue #14's target: with 2000 unrelated files, ``GET /api/runs/{id}/frames/{t}`` within 1.5x of
an empty folder's rate. Builds a small real run (a 30-frame rendered capture, a one-GPDM model,
a 200-particle run) and copies it into two data folders, one of them with 2000 unrelated files
in 40 subfolders. Each folder is served by a real uvicorn server (the app ``gpdmgraph serve``
builds, on 127.0.0.1) and one keep-alive HTTP client asks for frames in a cycle. The two folders
are measured in alternation, ``--rounds`` times, and the median rate of each is reported (this
2-core machine is shared; the median of interleaved rounds is what compares).

``--rescan`` also measures the old behaviour, where every run lookup walked the folder
(``rglob``), for the before/after comparison.

    python benchmarks/bench_data_index.py [--requests 400] [--rounds 5] [--rescan]
"""

from __future__ import annotations

import argparse
import shutil
import socket
import statistics
import tempfile
import threading
import time
from pathlib import Path

import httpx2 as httpx
import uvicorn
from small_runs import cli_run

from app.api import create_app
from app.guard import OutputGuard
from app.job_kinds import job_kinds
from app.jobs import JobManager
from app.routers.deps import AppState
from app.runs import RUN_SUFFIX, Registry
from app.security import SitePolicy
from app.store import AnnotationStore

RUN_ID = "runs--r"


def make_run(data: Path) -> None:
    cli_run(data / "bundles/b", data / "models/m.gpdmgraph.npz", data / "runs/r", "1:30", "1:60",
            5, 200)


def add_unrelated(data: Path, n: int = 2000, folders: int = 40) -> None:
    for i in range(n):
        folder = data / "unrelated" / f"f{i % folders:02d}"
        folder.mkdir(parents=True, exist_ok=True)
        (folder / f"note-{i}.txt").write_text(f"unrelated file {i}\n")


def rescanning(registry: Registry) -> None:
    """The old lookup: every call walks the whole data folder."""

    def run_files(refresh: bool = True, force: bool = False) -> dict[str, Path]:
        files = sorted(registry.data_dir.rglob("*" + RUN_SUFFIX)) + registry.extra_runs
        return {registry.id_of(p): p for p in files if not p.name.startswith(".")}

    registry.run_files = run_files  # type: ignore[method-assign]


def lookup_us(registry: Registry, repeats: int = 5, n: int = 200) -> float:
    """Microseconds per ``registry.run(RUN_ID)`` of a loaded run (the per-request lookup)."""
    registry.run(RUN_ID)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(n):
            registry.run(RUN_ID)
        best = min(best, (time.perf_counter() - start) / n * 1e6)
    return best


class Served:
    """The app over one data folder, on a free port, in a thread."""

    def __init__(self, data: Path, rescan: bool = False):
        self.registry = registry = Registry(data)
        if rescan:
            rescanning(registry)
        store = AnnotationStore(data / "annotations.sqlite")
        self.jobs = JobManager(job_kinds(data, registry),
                               guard=OutputGuard(data, registry, store.path).check)
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            self.port = probe.getsockname()[1]
        state = AppState(data, registry, store, self.jobs,
                         site=SitePolicy("127.0.0.1", (self.port,)))
        config = uvicorn.Config(create_app(state), host="127.0.0.1", port=self.port,
                                log_level="warning")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        while not self.server.started:
            time.sleep(0.02)
        self.client = httpx.Client(base_url=f"http://127.0.0.1:{self.port}")

    def rate(self, requests: int) -> float:
        """Frame requests per second over ``requests`` requests (frames in a cycle)."""
        start = time.perf_counter()
        for i in range(requests):
            response = self.client.get(f"/api/runs/{RUN_ID}/frames/{i % 30}")
            assert response.status_code == 200, response.text
        return requests / (time.perf_counter() - start)

    def close(self) -> None:
        self.client.close()
        self.server.should_exit = True
        self.thread.join(10)
        self.jobs.shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--requests", type=int, default=400, help="requests per round")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    parser.add_argument("--rescan", action="store_true",
                        help="also measure the old per-request rescan of the folder")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        made = Path(tmp) / "made"
        make_run(made)
        empty, full = Path(tmp) / "empty", Path(tmp) / "full"
        shutil.copytree(made, empty)
        shutil.copytree(made, full)
        add_unrelated(full)
        cases = {"index, empty folder": Served(empty), "index, 2000 unrelated files": Served(full)}
        if args.rescan:
            cases["rescan, empty folder"] = Served(empty, rescan=True)
            cases["rescan, 2000 unrelated files"] = Served(full, rescan=True)
        lookups = {name: lookup_us(served.registry) for name, served in cases.items()}
        rates: dict[str, list[float]] = {name: [] for name in cases}
        try:
            for served in cases.values():
                served.rate(50)  # warm-up: load the run, open connections
            for _ in range(args.rounds):
                for name, served in cases.items():
                    rates[name].append(served.rate(args.requests))
        finally:
            for served in cases.values():
                served.close()
    print(f"frame requests per second, median of {args.rounds} interleaved rounds of "
          f"{args.requests} (min-max):")
    for name, values in rates.items():
        print(f"  {name:30s} {statistics.median(values):7.0f}  "
              f"({min(values):.0f}-{max(values):.0f})")
    print("run lookup (Registry.run, in-process, min of 5 x 200):")
    for name, value in lookups.items():
        print(f"  {name:30s} {value:9.1f} us")
    ratio = statistics.median(rates["index, empty folder"]) / statistics.median(
        rates["index, 2000 unrelated files"])
    print(f"empty / 2000 files = {ratio:.2f}x (target <= 1.5x)")
    if args.rescan:
        old = statistics.median(rates["rescan, empty folder"]) / statistics.median(
            rates["rescan, 2000 unrelated files"])
        print(f"before (rescan per request): empty / 2000 files = {old:.2f}x")


if __name__ == "__main__":
    main()
