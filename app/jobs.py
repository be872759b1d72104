"""Background jobs (training, rendering, tracking) with progress and cancel.

A job kind is a function ``fn(params, report) -> dict``; ``report(fraction, message)`` records
progress and raises :class:`Cancelled` once the job has been cancelled, so a long job stops at its
next progress report. Jobs run one at a time on a worker thread (this is a 2-core machine and the
library's numerics are already vectorised); their state is kept in memory and shown by the API.
"""

from __future__ import annotations

import threading
import time
import traceback
import uuid
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

from gpdmgraph.errors import InputError

Report = Callable[[float, str], None]
JobFn = Callable[[dict, Report], dict]
STATES = ("queued", "running", "done", "failed", "cancelled")


class Cancelled(Exception):
    """Raised inside a job's progress report after the job was cancelled."""


@dataclass
class Job:
    """One job's state as the API shows it."""

    id: str
    kind: str
    params: dict
    state: str = "queued"
    progress: float = 0.0
    message: str = ""
    result: dict | None = None
    error: str | None = None
    created: float = field(default_factory=time.time)
    finished: float | None = None
    cancel_event: threading.Event = field(default_factory=threading.Event, repr=False)

    def to_dict(self) -> dict:
        return {"id": self.id, "kind": self.kind, "params": self.params, "state": self.state,
                "progress": self.progress, "message": self.message, "result": self.result,
                "error": self.error, "created": self.created, "finished": self.finished}


class JobManager:
    """Starts, tracks and cancels jobs of the registered kinds."""

    def __init__(self, kinds: dict[str, JobFn], workers: int = 1):
        self.kinds = dict(kinds)
        self._jobs: dict[str, Job] = {}
        self._lock = threading.Lock()
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="gpdmgraph-job")

    def start(self, kind: str, params: dict) -> Job:
        """Queue a job; KeyError for an unknown kind."""
        if kind not in self.kinds:
            raise KeyError(f"unknown job kind {kind!r}; known: {sorted(self.kinds)}")
        job = Job(uuid.uuid4().hex[:12], kind, dict(params))
        with self._lock:
            self._jobs[job.id] = job
        self._pool.submit(self._run, job)
        return job

    def _run(self, job: Job) -> None:
        if job.cancel_event.is_set():
            self._finish(job, "cancelled", error="cancelled before it started")
            return
        with self._lock:
            job.state = "running"

        def report(fraction: float, message: str) -> None:
            with self._lock:
                job.progress = float(min(max(fraction, 0.0), 1.0))
                job.message = message
            if job.cancel_event.is_set():
                raise Cancelled

        try:
            result = self.kinds[job.kind](job.params, report)
        except Cancelled:
            self._finish(job, "cancelled", error="cancelled")
        except InputError as exc:
            self._finish(job, "failed", error=str(exc))
        except Exception as exc:  # a job's crash must not take the server down; keep the reason
            self._finish(job, "failed", error=f"{type(exc).__name__}: {exc}\n"
                                              f"{traceback.format_exc(limit=3)}")
        else:
            self._finish(job, "done", result=result)

    def _finish(self, job: Job, state: str, result: dict | None = None,
                error: str | None = None) -> None:
        with self._lock:
            job.state = state
            job.result = result
            job.error = error
            job.finished = time.time()
            if state == "done":
                job.progress = 1.0

    def get(self, job_id: str) -> Job:
        with self._lock:
            if job_id not in self._jobs:
                raise KeyError(f"unknown job {job_id!r}")
            return self._jobs[job_id]

    def list(self) -> list[Job]:
        with self._lock:
            return sorted(self._jobs.values(), key=lambda j: j.created, reverse=True)

    def cancel(self, job_id: str) -> Job:
        """Ask a job to stop (it stops at its next progress report)."""
        job = self.get(job_id)
        job.cancel_event.set()
        return job

    def wait(self, job_id: str, timeout_s: float) -> Job:
        """Block until the job has finished or the timeout passed (for the CLI and tests)."""
        deadline = time.monotonic() + timeout_s
        job = self.get(job_id)
        while job.state in ("queued", "running") and time.monotonic() < deadline:
            time.sleep(0.02)
        return job

    def shutdown(self) -> None:
        for job in self.list():
            job.cancel_event.set()
        self._pool.shutdown(wait=False, cancel_futures=True)
