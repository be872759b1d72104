"""A tiny real data folder for the API's security and fuzz tests: a 12-frame rendered bundle,
a one-GPDM model trained for 3 iterations and a 20-particle run of it (seconds to make)."""

from __future__ import annotations

import io
import socket
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from app.api import AppState
from app.guard import OutputGuard
from app.job_kinds import job_kinds
from app.jobs import JobManager
from app.runs import Registry
from app.security import SitePolicy
from app.store import AnnotationStore
from gpdmgraph.cli import main
from gpdmgraph.errors import InputError

RUN_ID = "runs--r"
BUNDLE_ID = "bundles/b"
MODEL = "models/m.gpdmgraph.npz"
HOST, PORT, SCENE_PORT = "127.0.0.1", 8000, 8001


def tiny_bvh(frames: int = 2) -> bytes:
    """A valid BVH of two joints and ``frames`` frames, 300-odd bytes (uploads under a small
    limit; the content is checked by the BVH parser before it is kept)."""
    rows = "".join(f"0 90 {t} 0 0 0 0 0 0\n" for t in range(frames))
    return ("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition "
            "Zposition Zrotation Xrotation Yrotation\n  JOINT Chest\n  {\n    OFFSET 0 10 0\n"
            "    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n      OFFSET 0 "
            f"10 0\n    }}\n  }}\n}}\nMOTION\nFrames: {frames}\nFrame Time: 0.0333333\n"
            f"{rows}").encode()


def make_data(data: Path) -> Path:
    """Bundle ``bundles/b``, model ``models/m.gpdmgraph.npz``, run ``runs/r`` under ``data``."""
    quiet = io.StringIO()
    with redirect_stdout(quiet), redirect_stderr(quiet):
        assert main(["render", "07_05", "--frames", "1:12", "--out", str(data / BUNDLE_ID)]) == 0
        assert main(["train", "07_01", "--frames", "1:40", "--method", "gpdm", "--iterations",
                     "3", "--out", str(data / MODEL)]) == 0
        assert main(["track", str(data / BUNDLE_ID), "--model", str(data / MODEL), "--method",
                     "gpdm", "--particles", "20", "--out", str(data / "runs/r")]) == 0
    return data


def make_state(data: Path) -> AppState:
    """The app state ``gpdmgraph serve --data DATA`` builds (the database in the folder, the
    output guard on the jobs, the site policy of 127.0.0.1:8000 and the scene on 8001)."""
    registry = Registry(data)
    store = AnnotationStore(data / "annotations.sqlite")
    jobs = JobManager(job_kinds(data, registry), guard=OutputGuard(data, registry,
                                                                   store.path).check)
    return AppState(data, registry, store, jobs, scene_url=f"http://{HOST}:{SCENE_PORT}/",
                    site=SitePolicy(HOST, (PORT, SCENE_PORT)))


def free_port() -> int:
    """A port nothing listens on now (the OS's choice)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(data: Path, attempts: int = 5, **options):
    """A started :class:`app.server.AppServer` on two free ports. Other test runs share this
    machine: a port they take between its choice here and the server binding it (refused with
    a "--port" InputError, nothing started) is chosen again, up to ``attempts`` times."""
    from app.server import AppServer

    for attempt in range(attempts):
        server = AppServer(data, port=free_port(), viser_port=free_port(), **options)
        try:
            return server.start()
        except InputError as exc:
            server.jobs.shutdown()
            if not str(exc).startswith("--port") or attempt == attempts - 1:
                raise
    raise AssertionError("unreachable")
