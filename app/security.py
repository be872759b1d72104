"""Requests from other sites are refused, on both ports.

* **Host check** (every request): the ``Host`` header must name the bound host, ``localhost``,
  ``127.0.0.1`` or ``::1``. A page on ``evil.example`` whose name an attacker re-points at
  127.0.0.1 (DNS rebinding) sends ``Host: evil.example`` and is refused.
* **Origin check** (every state-changing request, and every websocket of the 3D scene): when
  the browser says where the request comes from (``Origin``, else ``Sec-Fetch-Site`` or
  ``Referer``), it must be one of the app's own pages (an allowed host on the app's ports). So
  a web page the user visits cannot upload, annotate, start jobs or drive the scene. Requests
  without those headers (curl, scripts, tests) are not from a browser page and pass.
* **Malformed request targets** (NUL bytes, invalid UTF-8 or lone surrogates, over-long paths
  or queries) are refused with 400/414 before any route sees them.

Used as ASGI middleware for FastAPI (:class:`SiteGuard`) and, through :func:`refusal`, by the
app server on every websocket that connects to viser's 3D scene.
"""

from __future__ import annotations

import ipaddress
import json
import math
import socket
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import unquote_to_bytes, urlsplit

from fastapi import HTTPException

LOCAL_NAMES = ("localhost", "127.0.0.1", "::1")
STATE_CHANGING = frozenset({"POST", "PUT", "PATCH", "DELETE"})
MAX_TARGET = 4096
"""Longest accepted request path or query string (characters)."""


@dataclass(frozen=True)
class SitePolicy:
    """Which hosts and origins are the app's own."""

    bound_host: str = "127.0.0.1"
    ports: tuple[int, ...] = ()
    """The app's ports (REST and scene); an origin on another port is another site. Empty:
    any port of an allowed host."""
    extra_hosts: tuple[str, ...] = field(default=())

    @property
    def hosts(self) -> frozenset[str]:
        names = {h.lower() for h in (*LOCAL_NAMES, self.bound_host, *self.extra_hosts)}
        return frozenset(n.strip("[]") for n in names)

    @property
    def wildcard(self) -> bool:
        """Bound to every interface (0.0.0.0 or ::): any IP literal names this machine."""
        return self.bound_host in ("0.0.0.0", "::", "")

    def host_allowed(self, hostname: str) -> bool:
        name = hostname.lower().strip("[]")
        if name in self.hosts:
            return True
        if self.wildcard:
            if name == socket.gethostname().lower():
                return True
            try:
                ipaddress.ip_address(name)
            except ValueError:
                return False
            return True
        return False

    def origin_allowed(self, origin: str) -> bool:
        """``origin`` (``http://127.0.0.1:8001``) is one of the app's own pages."""
        if not origin or origin == "null":
            return False
        try:
            parts = urlsplit(origin)
            port = parts.port
        except ValueError:
            return False
        if parts.scheme not in ("http", "https") or not parts.hostname:
            return False
        if port is None:
            port = 443 if parts.scheme == "https" else 80
        return self.host_allowed(parts.hostname) and (not self.ports or port in self.ports)


def split_host(header: str) -> str | None:
    """The host name of a ``Host`` header (``127.0.0.1:8000`` -> ``127.0.0.1``), or None."""
    if not header:
        return None
    try:
        return urlsplit("//" + header).hostname
    except ValueError:
        return None


def refusal(policy: SitePolicy, method: str, headers: dict[str, str]) -> tuple[int, str] | None:
    """(status, reason) when a request with these (lower-case) headers must be refused."""
    host = split_host(headers.get("host", ""))
    if host is None or not policy.host_allowed(host):
        return 403, (f"Host {headers.get('host', '')[:80]!r} is not this app's address "
                     "(open the app at the address 'gpdmgraph serve' printed)")
    if method.upper() not in STATE_CHANGING and method != "WEBSOCKET":
        return None
    origin = headers.get("origin")
    if origin is not None:
        if not policy.origin_allowed(origin):
            return 403, f"request from another site ({origin[:80]!r}) refused"
        return None
    if headers.get("sec-fetch-site") == "cross-site":
        return 403, "request from another site refused (Sec-Fetch-Site: cross-site)"
    referer = headers.get("referer")
    if referer:
        parts = urlsplit(referer)
        if not policy.origin_allowed(f"{parts.scheme}://{parts.netloc}"):
            return 403, "request from another site refused (Referer)"
    return None


def target_problem(raw_path: bytes, query: bytes) -> tuple[int, str] | None:
    """(status, reason) for a malformed request target: NUL, invalid UTF-8, too long."""
    for what, raw in (("path", raw_path), ("query", query)):
        if len(raw) > MAX_TARGET:
            return 414, f"request {what} is longer than {MAX_TARGET} characters"
        try:
            text = unquote_to_bytes(raw).decode("utf-8")
        except UnicodeError:
            return 400, f"request {what} is not valid UTF-8 (or holds a lone surrogate)"
        if "\x00" in text:
            return 400, f"request {what} contains a NUL character"
    return None


class SiteGuard:
    """ASGI middleware: the Host and Origin checks and malformed targets, before routing."""

    def __init__(self, app: Callable, policy: SitePolicy):
        self.app = app
        self.policy = policy

    async def __call__(self, scope: dict, receive: Callable, send: Callable) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = _headers(scope.get("headers", ()))
        method = scope.get("method", "WEBSOCKET") if scope["type"] == "http" else "WEBSOCKET"
        problem = target_problem(scope.get("raw_path") or scope["path"].encode(),
                                 scope.get("query_string", b"")) \
            or refusal(self.policy, method, headers)
        if problem is None:
            await self.app(scope, receive, send)
            return
        status, reason = problem
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008, "reason": reason[:120]})
            return
        body = json.dumps({"detail": reason}).encode()
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})


class BodyTooLarge(HTTPException):
    """A request body over :class:`BodyLimit`'s limit, met while reading it (the API answers
    413 with ``detail``)."""

    def __init__(self, limit: int):
        super().__init__(413, f"request body is larger than the limit of {limit} bytes "
                              "(files go to POST /api/uploads)")


class BodyLimit:
    """ASGI middleware: a request body (JSON of annotations, jobs) over ``limit`` bytes is
    refused with 413, by its declared Content-Length before reading, or while it streams in;
    the paths in ``exempt`` (uploads, which have their own, larger limit) are not limited
    here. Without it a 60 MB annotation was read whole and its 422 echoed it back."""

    def __init__(self, app: Callable, limit: int, exempt: tuple[str, ...] = ()):
        self.app = app
        self.limit = limit
        self.exempt = exempt

    async def __call__(self, scope: dict, receive: Callable, send: Callable) -> None:
        if scope["type"] != "http" or scope["path"] in self.exempt:
            await self.app(scope, receive, send)
            return
        declared = _headers(scope.get("headers", ())).get("content-length", "")
        if declared.isdigit() and int(declared) > self.limit:
            body = json.dumps({"detail": BodyTooLarge(self.limit).detail}).encode()
            await send({"type": "http.response.start", "status": 413,
                        "headers": [(b"content-type", b"application/json"),
                                    (b"content-length", str(len(body)).encode())]})
            await send({"type": "http.response.body", "body": body})
            return
        received = 0

        async def limited() -> dict:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.limit:
                    raise BodyTooLarge(self.limit)  # FastAPI answers it as any HTTPException
            return message

        await self.app(scope, limited, send)


def _headers(raw: Iterable[tuple[bytes, bytes]]) -> dict[str, str]:
    return {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in raw}


MAX_ECHO_CHARS = 200
"""Longest text of a bad request's input echoed back in a 422 (the rest is counted)."""
MAX_ECHO_ITEMS = 20
"""Most items of a list (or keys of an object) echoed back in a 422."""


def _clip(text: str) -> str:
    if len(text) <= MAX_ECHO_CHARS:
        return text
    return f"{text[:MAX_ECHO_CHARS]}… ({len(text)} characters)"


def json_safe(value: Any) -> Any:
    """A copy that strict JSON can encode: NaN/infinity and undecodable text as strings (for
    echoing a bad request's input back in a 422, which must never become a 500), long text
    and long lists cut short (a 60 MB note was echoed back whole)."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, str):
        return _clip(value).encode("utf-8", "backslashreplace").decode("utf-8")
    if isinstance(value, bytes):
        return _clip(value.decode("utf-8", "backslashreplace"))
    if isinstance(value, dict):
        items = list(value.items())
        out = {str(json_safe(k)): json_safe(v) for k, v in items[:MAX_ECHO_ITEMS]}
        if len(items) > MAX_ECHO_ITEMS:
            out["…"] = f"{len(items) - MAX_ECHO_ITEMS} more keys"
        return out
    if isinstance(value, list | tuple):
        out = [json_safe(v) for v in value[:MAX_ECHO_ITEMS]]
        if len(value) > MAX_ECHO_ITEMS:
            out.append(f"… {len(value) - MAX_ECHO_ITEMS} more items")
        return out
    if value is None or isinstance(value, bool | int | float):
        return value
    return json_safe(str(value))
