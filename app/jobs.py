"""Background jobs (training, rendering, tracking, exports, an upload's conversion) with forms,
progress and cancel.

A job kind (:class:`JobKind`) is a pydantic model of its parameters (the form: fields, defaults,
limits, help) and a function ``run(params, report) -> dict``. :meth:`JobManager.start` checks
the parameters before anything runs: a bad value raises :class:`JobParamError` naming the field
(the API answers 422), and an output file that exists, or that a queued job will write, raises it
too (409) unless the parameters say ``overwrite``. ``report(fraction, message)`` records progress
and raises :class:`Cancelled` once the job has been cancelled, so a long job stops at its next
progress report. Jobs run one at a time per lane (:attr:`JobKind.lane`), each lane on its own
worker thread, in the order they were started: learning, rendering, tracking and exports share
the ``main`` lane (this is a 2-core machine and the library's numerics are already vectorised),
and an upload's conversion has a lane of its own, so a minute's video is converted while a long
learning job runs, never queued behind it (nor holding it up). At most one job per lane runs at
once. Their state is kept in memory and shown by the API, whatever the lane. A failed job's
error is one line; the traceback goes to the server's log.

Every change of a job raises its ``revision`` (under the manager's lock, so a job's copies are
ordered): a page that holds copies from a listing and from the live feed keeps the one with the
higher revision, whichever arrived last (:meth:`JobManager.snapshot`, :meth:`JobManager.snapshots`
take a copy that is whole, never half of one change).
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from gpdmgraph.errors import InputError

log = logging.getLogger(__name__)

Report = Callable[[float, str], None]
STATES = ("queued", "running", "done", "failed", "cancelled")
MAIN_LANE = "main"
"""The lane (worker) of every job kind that does not name another."""


class Cancelled(Exception):
    """Raised inside a job's progress report after the job was cancelled."""


class JobParamError(InputError):
    """Job parameters refused before the job starts: ``errors`` lists (field, message) pairs;
    ``status`` is 422 for a bad value, 409 for an output that would be overwritten."""

    def __init__(self, errors: list[tuple[str, str]], status: int = 422):
        super().__init__("; ".join(f"field {name!r}: {message}" for name, message in errors))
        self.errors = errors
        self.status = status


@dataclass(frozen=True)
class JobKind:
    """One kind of job: its title, its parameters' model and what it runs.

    ``resolve(params, taken)`` returns the parameters completed for this data folder (defaults
    that depend on what is there, such as a free output name: ``taken(path)`` says whether a
    file exists or a queued job will write it) and refuses those that are well typed but wrong
    here (a file that is not there) by raising :class:`JobParamError`;
    ``outputs(params)`` names the files the job will write, by field, which must not exist
    unless ``params.overwrite``; ``words(message)`` puts a failed job's error in the form's
    words (a command-line flag as the field it stands for). ``release(params)`` is called once
    the job has ended, whatever its end (done, failed, cancelled, also cancelled before it
    started or when the server stops with it queued): it removes what the job was handed (an
    upload's received file). An ``internal`` kind is started by the app itself (an upload's
    conversion), never from a form: ``GET /api/jobs/kinds`` leaves it out and ``POST
    /api/jobs`` refuses it. ``lane`` names the worker the job runs on: jobs of one lane run one
    at a time, in order; jobs of two lanes at the same time.
    """

    title: str
    params: type[BaseModel]
    run: Callable[[Any, Report], dict]
    resolve: Callable[[Any, Callable[[Path], bool]], Any] | None = None
    outputs: Callable[[Any], dict[str, Path]] | None = None
    words: Callable[[str], str] | None = None
    release: Callable[[Any], None] | None = None
    internal: bool = False
    lane: str = MAIN_LANE

    def form(self) -> dict:
        """What the jobs page builds its form from: the title and the JSON schema."""
        return {"title": self.title, "doc": (self.params.__doc__ or "").strip(),
                "schema": self.params.model_json_schema()}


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
    revision: int = 0
    """Raised by one on every change of the job (state, progress, result), under the lock."""
    cancel_event: threading.Event = field(default_factory=threading.Event, repr=False)
    outputs: dict[str, Path] = field(default_factory=dict, repr=False)
    checked: Any = field(default=None, repr=False)
    """The checked parameters (the kind's model) the job runs with."""
    released: bool = field(default=False, repr=False)

    def to_dict(self) -> dict:
        """The job as the API shows it (take it under the manager's lock:
        :meth:`JobManager.snapshot`)."""
        return {"id": self.id, "kind": self.kind, "params": self.params, "state": self.state,
                "progress": self.progress, "message": self.message, "result": self.result,
                "error": self.error, "created": self.created, "finished": self.finished,
                "revision": self.revision}


Listener = Callable[[dict], None]
"""Called with a job's copy (:meth:`Job.to_dict`, taken under the lock right after the change)
whenever its state or progress changed, on the thread that changed it."""


def one_line(text: str) -> str:
    """A message on one line (a job's error as the jobs page shows it)."""
    return " ".join(str(text).split())


def _message(error: dict) -> str:
    """One pydantic error in the form's words: an empty required field says so (pydantic
    said "String should have at least 1 character" or "List should have at least 1 item
    after validation, not 0"), a validator's message comes without "Value error, "."""
    if (error.get("ctx") or {}).get("min_length") == 1:
        if error["type"] == "string_too_short":
            return "required: this field is empty"
        if error["type"] == "too_short":
            return "required: give at least one (comma separated)"
    return error["msg"].removeprefix("Value error, ")


def validation_errors(exc: ValidationError) -> list[tuple[str, str]]:
    """pydantic's errors as (field, message) pairs; the field is the dotted location."""
    return [(".".join(str(p) for p in e["loc"]) or "params", _message(e))
            for e in exc.errors()]


class JobManager:
    """Starts, tracks and cancels jobs of the registered kinds."""

    def __init__(self, kinds: dict[str, JobKind], progress_interval_s: float = 0.2,
                 guard: Callable[[dict[str, Path]], None] | None = None):
        self.kinds = dict(kinds)
        self.guard = guard
        """Raises (JobParamError, 409) for outputs that would replace a file in use, even with
        overwrite (app.guard.OutputGuard.check); checked at submission and at start."""
        self._jobs: dict[str, Job] = {}
        self._lock = threading.Lock()
        self._start_lock = threading.Lock()  # check outputs and reserve them as one step
        self._pools = {lane: ThreadPoolExecutor(max_workers=1,
                                                thread_name_prefix=f"gpdmgraph-job-{lane}")
                       for lane in sorted({spec.lane for spec in self.kinds.values()})}
        """One worker per lane (:attr:`JobKind.lane`); its threads start with its first job."""
        self._listeners: list[Listener] = []
        self.progress_interval_s = progress_interval_s

    def subscribe(self, listener: Listener) -> None:
        """Call ``listener(copy)`` on every change of any job (progress at most every
        ``progress_interval_s`` per job)."""
        self._listeners.append(listener)

    def _changed(self, job: Job) -> None:
        copy = self.snapshot(job.id)
        for listener in list(self._listeners):
            try:
                listener(copy)
            except Exception:  # a listener's bug must not stop the job
                log.exception("job listener failed")

    def public_kinds(self) -> dict[str, JobKind]:
        """The kinds a form may start (not the app's own, such as an upload's conversion)."""
        return {name: spec for name, spec in self.kinds.items() if not spec.internal}

    def validate(self, kind: str, params: dict,
                 internal: bool = False) -> tuple[BaseModel, dict[str, Path]]:
        """The checked parameters and the outputs of a job (JobParamError when refused); an
        internal kind only when ``internal`` (the app starts it, not a request's body)."""
        if kind not in self.kinds:
            raise JobParamError([("kind", f"unknown job kind {kind!r}; known: "
                                          f"{', '.join(sorted(self.public_kinds()))}")])
        spec = self.kinds[kind]
        if spec.internal and not internal:
            raise JobParamError([("kind", f"a {kind!r} job is started by the app itself "
                                          f"({spec.title.lower()}), not by a request; known: "
                                          f"{', '.join(sorted(self.public_kinds()))}")])
        try:
            model = spec.params.model_validate(params)
        except ValidationError as exc:
            raise JobParamError(validation_errors(exc)) from None
        if spec.resolve is not None:
            model = spec.resolve(model, self._taken)
        outputs = {} if spec.outputs is None else spec.outputs(model)
        if not getattr(model, "overwrite", False):
            self._refuse_taken(outputs)
        if self.guard is not None:
            self.guard(outputs)
        return model, outputs

    def _reserved(self, skip: Job | None = None) -> set[Path]:
        """The outputs of queued and running jobs (but ``skip``)."""
        with self._lock:
            return {p for j in self._jobs.values() if j is not skip
                    and j.state in ("queued", "running") for p in j.outputs.values()}

    def _taken(self, path: Path) -> bool:
        return path.exists() or Path(path) in self._reserved()

    def will_write(self, path: Path) -> bool:
        """Whether a queued or running job will write ``path`` (an upload of that name is
        refused then: the job would replace it, or fail on it)."""
        return Path(path) in self._reserved()

    def _refuse_taken(self, outputs: dict[str, Path], skip: Job | None = None) -> None:
        reserved = self._reserved(skip)
        for name, path in outputs.items():
            if path.exists() or path in reserved:
                why = "exists" if path.exists() else "will be written by a queued job"
                raise JobParamError([(name, f"{path.name} {why}; choose another name or set "
                                            "overwrite")], status=409)

    def start(self, kind: str, params: dict, internal: bool = False) -> Job:
        """Check the parameters and queue a job (JobParamError when refused); ``internal``
        lets the app start one of its own kinds (:attr:`JobKind.internal`)."""
        with self._start_lock:
            model, outputs = self.validate(kind, params, internal)
            job = Job(uuid.uuid4().hex[:12], kind, model.model_dump(mode="json"),
                      outputs=outputs, revision=1, checked=model)
            with self._lock:
                self._jobs[job.id] = job
        self._changed(job)
        self._pools[self.kinds[kind].lane].submit(self._run, job)
        return job

    def _release(self, job: Job) -> None:
        """The kind's ``release`` of this job, once (see :class:`JobKind`)."""
        release = self.kinds[job.kind].release
        with self._lock:
            if job.released or release is None:
                return
            job.released = True
        try:
            release(job.checked)
        except Exception:  # what is left behind is logged; the job's end stands
            log.exception("job %s (%s): releasing its files failed", job.id, job.kind)

    def _run(self, job: Job) -> None:
        try:
            self._run_job(job, job.checked)
        finally:
            self._release(job)  # already released by _finish unless that failed

    def _run_job(self, job: Job, model: BaseModel) -> None:
        if job.cancel_event.is_set():
            self._finish(job, "cancelled", error="cancelled before it started")
            return
        with self._lock:
            job.state = "running"
            job.revision += 1
        self._changed(job)
        last = [0.0]

        def report(fraction: float, message: str) -> None:
            with self._lock:
                job.progress = float(min(max(fraction, 0.0), 1.0))
                job.message = message
                job.revision += 1
            now = time.monotonic()
            if now - last[0] >= self.progress_interval_s:
                last[0] = now
                self._changed(job)
            if job.cancel_event.is_set():
                raise Cancelled

        try:
            if not getattr(model, "overwrite", False):
                self._refuse_taken(job.outputs, skip=job)  # written since it was queued
            if self.guard is not None:
                self.guard(job.outputs)  # in use by a run made since it was queued
            result = self.kinds[job.kind].run(model, report)
        except Cancelled:
            self._finish(job, "cancelled", error="cancelled")
        except InputError as exc:
            words = self.kinds[job.kind].words
            error = one_line(str(exc))
            self._finish(job, "failed", error=error if words is None else words(error))
        except Exception as exc:  # a job's crash must not take the server down; keep the reason
            log.exception("job %s (%s) failed", job.id, job.kind)
            self._finish(job, "failed", error=one_line(f"{type(exc).__name__}: {exc}"))
        else:
            self._finish(job, "done", result=result)

    def _finish(self, job: Job, state: str, result: dict | None = None,
                error: str | None = None) -> None:
        self._release(job)  # before the end is seen: a page told "done" sees no leftovers
        with self._lock:
            job.state = state
            job.result = result
            job.error = error
            job.finished = time.time()
            if state == "done":
                job.progress = 1.0
            job.revision += 1
        self._changed(job)

    def get(self, job_id: str) -> Job:
        with self._lock:
            if job_id not in self._jobs:
                raise KeyError(f"unknown job {job_id!r}")
            return self._jobs[job_id]

    def list(self) -> list[Job]:
        with self._lock:
            return sorted(self._jobs.values(), key=lambda j: j.created, reverse=True)

    def snapshot(self, job_id: str) -> dict:
        """A whole copy of one job as the API shows it (KeyError for an unknown id)."""
        with self._lock:
            if job_id not in self._jobs:
                raise KeyError(f"unknown job {job_id!r}")
            return self._jobs[job_id].to_dict()

    def snapshots(self) -> list[dict]:
        """Whole copies of every job, newest first, all taken in one step."""
        with self._lock:
            jobs = sorted(self._jobs.values(), key=lambda j: j.created, reverse=True)
            return [job.to_dict() for job in jobs]

    def cancel(self, job_id: str) -> dict:
        """Ask a job to stop (it stops at its next progress report); its copy as it is now."""
        job = self.get(job_id)
        job.cancel_event.set()
        return self.snapshot(job_id)

    def wait(self, job_id: str, timeout_s: float) -> Job:
        """Block until the job has finished or the timeout passed (for the CLI and tests)."""
        deadline = time.monotonic() + timeout_s
        job = self.get(job_id)
        while job.state in ("queued", "running") and time.monotonic() < deadline:
            time.sleep(0.02)
        return job

    def shutdown(self) -> None:
        """Cancel every job; a queued one never runs, and what it was handed is released."""
        for job in self.list():
            job.cancel_event.set()
        for pool in self._pools.values():
            pool.shutdown(wait=False, cancel_futures=True)
        for job in self.list():
            if job.state == "queued":
                self._release(job)
