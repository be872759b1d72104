"""Live updates: an in-process event hub that every open view subscribes to.

Three topics: ``annotations`` (created / updated / deleted, from the REST API and the 3D scene
alike, since the :class:`~app.store.AnnotationStore` reports them), ``jobs`` (every state change
and progress, from the :class:`~app.jobs.JobManager`) and ``runs`` (run files that appeared,
changed or went away under the data folder, found by :class:`RunWatcher`). The static pages
follow them as server-sent events (``GET /api/events``, :mod:`app.routers.events`).

For the 3D scene (viser): ``AppServer.events.subscribe(callback)`` calls ``callback(event)`` for
every event, on the thread that published it (a job's worker, a request's thread, the run
watcher): keep it short and thread-safe, e.g. set a flag or refresh a GUI handle. It returns the
function that unsubscribes.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

from gpdmgraph.track.run import run_paths

if TYPE_CHECKING:
    from app.jobs import JobManager
    from app.runs import Registry
    from app.store import AnnotationStore

log = logging.getLogger(__name__)

TOPICS = ("annotations", "runs", "jobs")


@dataclass(frozen=True)
class Event:
    """One change: ``topic`` (annotations, runs, jobs), ``action`` (created, updated, deleted;
    changed for runs; the job's state for jobs), ``data`` (the annotation, the job, or the run
    ids added / changed / removed), numbered in publishing order from 1."""

    id: int
    topic: str
    action: str
    data: dict
    time: float = field(default_factory=time.time)

    def to_dict(self) -> dict:
        return asdict(self)


Subscriber = Callable[[Event], None]


class EventHub:
    """Publish / subscribe for one process; thread-safe; keeps the last ``history`` events so
    a reconnecting page can catch up (:meth:`since`)."""

    def __init__(self, history: int = 256):
        self._subscribers: list[Subscriber] = []
        self._history: deque[Event] = deque(maxlen=history)
        self._lock = threading.Lock()
        self._next_id = 1
        self.closed = False
        self.epoch = uuid.uuid4().hex[:8]
        """Names this hub's numbering: an id of another hub (a server since restarted) is not
        comparable with this one's."""

    def subscribe(self, subscriber: Subscriber) -> Callable[[], None]:
        """Call ``subscriber(event)`` for every event from now on; returns the unsubscriber."""
        with self._lock:
            self._subscribers.append(subscriber)

        def unsubscribe() -> None:
            with self._lock:
                if subscriber in self._subscribers:
                    self._subscribers.remove(subscriber)
        return unsubscribe

    def publish(self, topic: str, action: str, data: dict) -> Event:
        """Number the event, keep it, and hand it to every subscriber (a failing subscriber is
        logged and skipped, never the publisher's problem)."""
        if topic not in TOPICS:
            raise ValueError(f"unknown event topic {topic!r}; known: {', '.join(TOPICS)}")
        with self._lock:
            event = Event(self._next_id, topic, action, data)
            self._next_id += 1
            self._history.append(event)
            subscribers = list(self._subscribers)
        for subscriber in subscribers:
            try:
                subscriber(event)
            except Exception:
                log.exception("event subscriber failed on %s/%s", topic, action)
        return event

    def since(self, event_id: int) -> list[Event]:
        """The kept events after ``event_id`` (all kept ones for 0)."""
        with self._lock:
            return [e for e in self._history if e.id > event_id]

    @property
    def last_id(self) -> int:
        with self._lock:
            return self._next_id - 1

    def close(self) -> None:
        """Say the process is stopping: the event streams end within a second (their pages
        reconnect by themselves once a server is back)."""
        self.closed = True


def connect(hub: EventHub, store: AnnotationStore, jobs: JobManager) -> None:
    """Publish the store's annotation changes and the manager's job changes on ``hub``."""
    store.subscribe(lambda action, item: hub.publish("annotations", action, item))

    def job_changed(job: dict) -> None:
        hub.publish("jobs", job["state"], job)
    jobs.subscribe(job_changed)


class RunWatcher:
    """Looks for run files that appeared, changed or went away (every ``interval_s`` on its own
    thread once started, or when :meth:`check` is called) and publishes them on ``runs``."""

    def __init__(self, registry: Registry, hub: EventHub, interval_s: float = 1.0):
        self.registry = registry
        self.hub = hub
        self.interval_s = interval_s
        self._seen = self._snapshot()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def _snapshot(self) -> dict[str, tuple[float, float]]:
        """Run id -> (its .run.npz's time, its .run.json's, -1 when missing): a summary file
        that appears or changes later (a save's second step) is a change of the run too."""
        out = {}
        for run_id, path in self.registry.run_files().items():
            try:
                npz = path.stat().st_mtime
            except OSError:  # removed between listing and stat
                continue
            try:
                summary = run_paths(path)[1].stat().st_mtime
            except OSError:
                summary = -1.0
            out[run_id] = (npz, summary)
        return out

    def check(self) -> Event | None:
        """Compare with the last look; publish and return the change, if any."""
        with self._lock:
            now = self._snapshot()
            before, self._seen = self._seen, now
        added = sorted(set(now) - set(before))
        removed = sorted(set(before) - set(now))
        changed = sorted(k for k in set(now) & set(before) if now[k] != before[k])
        if not (added or removed or changed):
            return None
        return self.hub.publish("runs", "changed",
                                {"added": added, "changed": changed, "removed": removed})

    def start(self) -> RunWatcher:
        self._thread = threading.Thread(target=self._loop, name="gpdmgraph-run-watcher",
                                        daemon=True)
        self._thread.start()
        return self

    def _loop(self) -> None:
        while not self._stop.wait(self.interval_s):
            try:
                self.check()
            except Exception:  # a folder that cannot be listed this time: try again later
                log.exception("looking for new runs failed")

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5)
