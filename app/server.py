"""One process, two servers: FastAPI (uvicorn) for the REST API and pages, viser for the scene.

viser is not an ASGI app, so it runs beside uvicorn on its own port and threads; both share the
data folder, the run registry, the annotation store and the jobs. Both bind to 127.0.0.1 unless
told. Every browser tab that opens the scene gets its own :class:`Session` (its own scene and
GUI on viser's per-client handles: time cursor, run, layers, picked pose, live filter), built
when it connects and dropped when it leaves.
"""

from __future__ import annotations

import contextlib
import errno
import io
import logging
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import uvicorn
import viser

from app.api import AppState, create_app
from app.events import EventHub, RunWatcher, connect
from app.guard import OutputGuard
from app.gui import Gui
from app.job_kinds import job_kinds
from app.jobs import JobManager
from app.runs import Registry
from app.scene import SceneView
from app.security import SitePolicy, refusal
from app.store import AnnotationStore
from gpdmgraph.errors import InputError

log = logging.getLogger(__name__)


@dataclass
class Session:
    """One browser tab's scene and controls."""

    client: viser.ClientHandle
    scene: SceneView
    gui: Gui

DEFAULT_HOST = "127.0.0.1"
RESOLVE_TIMEOUT_S = 3.0


def resolve_host(host: str, timeout_s: float = RESOLVE_TIMEOUT_S) -> tuple:
    """The first TCP address of ``host`` (a name or an IP); an InputError when it does not
    resolve within ``timeout_s`` (a name the resolver cannot answer must not hang start-up)."""
    if not host or "\x00" in host or len(host) > 253:
        raise InputError(f"--host {host[:40]!r} is not a host name or address")
    answer: dict = {}

    def lookup() -> None:
        try:
            answer["infos"] = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
        except (OSError, UnicodeError) as exc:
            answer["error"] = exc

    # A daemon thread: a resolver that never answers must not keep the process from exiting.
    thread = threading.Thread(target=lookup, name="gpdmgraph-resolve", daemon=True)
    thread.start()
    thread.join(timeout_s)
    if thread.is_alive():
        raise InputError(f"--host {host!r} did not resolve within {timeout_s:g} s")
    if "error" in answer:
        raise InputError(f"--host {host!r} does not resolve to an address "
                         f"({answer['error']})")
    infos = answer["infos"]
    if not infos:
        raise InputError(f"--host {host!r} does not resolve to an address")
    family, _, _, _, address = infos[0]
    return family, address[0]


def check_address(host: str, ports: tuple[int, ...]) -> None:
    """Before anything starts: ``host`` resolves and every one of ``ports`` is free on it, so
    both servers get the ports asked for or none starts. Raises InputError naming the flag."""
    for port in ports:
        if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
            raise InputError(f"--port: port {port!r} is outside 1..65535 (the 3D scene uses "
                             "PORT+1)")
    family, address = resolve_host(host)
    for port in ports:
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind((address, port))
            except PermissionError:
                raise InputError(f"--port: port {port} on {host} needs more privileges; "
                                 "use a port above 1023") from None
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:
                    raise InputError(f"--port: port {port} on {host} is already in use; "
                                     "choose another --port") from None
                if exc.errno == errno.EADDRNOTAVAIL:
                    raise InputError(f"--host {host!r} is not an address of this machine") \
                        from None
                raise InputError(f"--port: cannot listen on {host}:{port} ({exc.strerror})") \
                    from None


@contextlib.contextmanager
def viser_quiet() -> Iterator[None]:
    """What viser prints on stdout goes to the log instead. viser (1.1.1) prints a box with its
    HTTP and websocket addresses when it starts and "(viser) Server stopped" when it stops,
    whatever ``verbose`` says: a new user saw two addresses before the app's own line (which
    names both), and ``gpdmgraph demo --json`` printed them after its JSON object, where
    stdout is for results. (Process-wide while it lasts: start and stop only.)"""
    said = io.StringIO()
    try:
        with contextlib.redirect_stdout(said):
            yield
    finally:
        if said.getvalue().strip():
            log.info("viser: %s", " ".join(said.getvalue().split()))


@dataclass
class AppServer:
    """The running app: call :meth:`start`, then open :attr:`url`; :meth:`stop` ends both."""

    data_dir: Path
    runs: list[Path] = field(default_factory=list)
    host: str = DEFAULT_HOST
    port: int = 8000
    viser_port: int | None = None

    def __post_init__(self) -> None:
        self.data_dir = Path(self.data_dir).resolve()
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.registry = Registry(self.data_dir, self.runs)
        self.store = AnnotationStore(self.data_dir / "annotations.sqlite")
        self.jobs = JobManager(job_kinds(self.data_dir, self.registry, api_url=self.url),
                               guard=OutputGuard(self.data_dir, self.registry,
                                                 self.store.path).check)
        self.events = EventHub()
        """Annotations, runs and jobs as they change (:mod:`app.events`): the pages follow it
        at /api/events; a scene subscribes with ``events.subscribe(callback)``."""
        connect(self.events, self.store, self.jobs)
        self.run_watcher = RunWatcher(self.registry, self.events)
        self.viser: viser.ViserServer | None = None
        self.sessions: dict[int, Session] = {}
        self._sessions_lock = threading.Lock()
        self._uvicorn: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    @property
    def scene_url(self) -> str:
        return f"http://{self.host}:{self.viser_port or self.port + 1}/"

    def start(self, timeout_s: float = 20.0) -> AppServer:
        """Start viser and uvicorn (on a background thread) and wait until both listen.

        The host and both ports are checked first (:func:`check_address`): a bad one is an
        InputError and nothing has started. viser moves to the next free port when its own is
        taken; the app refuses that, so the scene is where the printed URL says."""
        wanted = self.viser_port or self.port + 1
        check_address(self.host, (self.port, wanted))
        policy = SitePolicy(bound_host=self.host, ports=(self.port, wanted))
        with viser_quiet():
            self.viser = viser.ViserServer(host=self.host, port=wanted, verbose=False)
        self.viser_port = self.viser.get_port()
        if self.viser_port != wanted:
            with viser_quiet():
                self.viser.stop()
            raise InputError(f"--port: port {wanted} of the 3D scene was taken while starting")
        self.viser.scene.set_up_direction("+y")
        self.viser._websock_server.on_client_connect(self._screen)  # see _screen
        self.viser.on_client_connect(self._connect)
        self.viser.on_client_disconnect(self._disconnect)
        state = AppState(self.data_dir, self.registry, self.store, self.jobs,
                         scene_url=self.scene_url, events=self.events, site=policy)
        config = uvicorn.Config(create_app(state), host=self.host, port=self.port,
                                log_level="warning")
        self._uvicorn = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._uvicorn.run, name="gpdmgraph-http",
                                        daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self._uvicorn.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                self.stop()
                raise InputError(f"--port: the HTTP server did not start on "
                                 f"{self.host}:{self.port} (taken while starting?)")
            time.sleep(0.05)
        self.run_watcher.start()
        return self

    def _connect(self, client: viser.ClientHandle) -> None:
        if not self._own_page(client):
            return
        scene = SceneView(client, self.registry)
        gui = Gui(client, scene, self.registry, self.store, jobs=self.jobs,
                  start_export=self.start_overlay_export, api_url=self.url, events=self.events)
        with self._sessions_lock:
            self.sessions[client.client_id] = Session(client, scene, gui)

    def _connection(self, client_id: int):
        """viser's websocket connection of a client (private in viser 1.1.1), or None."""
        server = getattr(self.viser, "_websock_server", None)
        return getattr(server, "_live_connections", {}).get(client_id)

    def _foreign(self, connection) -> str | None:
        """Why a scene websocket comes from another site (its Origin or Host), or None."""
        request = getattr(connection, "request", None)
        if request is None:
            return None
        headers = {k.lower(): v for k, v in request.headers.raw_items()}
        policy = SitePolicy(bound_host=self.host, ports=(self.port, self.viser_port or 0))
        problem = refusal(policy, "WEBSOCKET", headers)
        return None if problem is None else problem[1]

    async def _screen(self, client_connection) -> None:
        """The scene websocket's Host and Origin check. viser (1.1.1) has no handshake hook;
        its websocket server's connect callbacks run right after the handshake, before it
        sends the client anything, so a tab from another site is closed there (1008)."""
        connection = self._connection(client_connection.client_id)
        why = self._foreign(connection)
        if why is not None:
            log.warning("closed a 3D-scene connection: %s", why)
            await connection.close(1008, "another site")

    def _own_page(self, client: viser.ClientHandle) -> bool:
        """A tab that still connected from another site gets no session (no GUI, no run)."""
        return self._foreign(self._connection(client.client_id)) is None

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._sessions_lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.gui.close()

    def start_overlay_export(self, run_id: str) -> str:
        """Start the overlay MP4 export of a run as a background job; returns the job id."""
        return self.jobs.start("overlay", {"run": run_id}).id

    def session(self, timeout_s: float = 20.0) -> Session:
        """The first connected tab's session (waits for one; for tests and scripts)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._sessions_lock:
                if self.sessions:
                    return next(iter(self.sessions.values()))
            time.sleep(0.05)
        raise TimeoutError("no browser tab connected to the scene")

    def wait(self) -> None:
        """Block until interrupted (Ctrl-C)."""
        try:
            while self._thread is not None and self._thread.is_alive():
                self._thread.join(0.5)
        except KeyboardInterrupt:
            pass

    def stop(self) -> None:
        with self._sessions_lock:
            sessions, self.sessions = list(self.sessions.values()), {}
        for session in sessions:
            session.gui.close()
        self.run_watcher.stop()
        self.events.close()  # the event streams end, so uvicorn need not wait for them
        if self._uvicorn is not None:
            self._uvicorn.should_exit = True
        if self._thread is not None:
            self._thread.join(10)
        if self.viser is not None:
            with viser_quiet():
                self.viser.stop()
        self.jobs.shutdown()
