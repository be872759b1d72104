"""Links and state in the URL: ``?run=...&frame=...&view=...&tab=...&compare=...`` opens the
scene there, and the address follows the cursor, so a reload or a shared link comes back to the
same place.

viser's client keeps the page's query string to itself (its websocket URL drops it), so the tab
is asked for it: on connect a script (viser's ``RunJavascriptMessage``) finds the "Link" text
box by the one-off token it was created with and types ``location.href`` into it, which viser
sends back like any edit. The server then applies the link and, from then on, writes the state
into the address bar (``history.replaceState``, at most every :data:`WRITE_EVERY_S`, so playing
does not flood the page) and into the Link box, where a person can copy it or paste another
link to go there. The open tab is the page's own state: the script clicks the ``tab=`` tab once
the server applied the link, and writes ``tab=`` when a tab is clicked.
"""

from __future__ import annotations

import json
import secrets
import threading
from collections.abc import Callable
from dataclasses import dataclass
from urllib.parse import parse_qs, urlencode, urlsplit

from app.panels import Context, run_javascript

WRITE_EVERY_S = 0.3
TABS = ("Latent", "Filter", "Coach", "Notes", "Jobs")
STATE_KEYS = ("run", "frame", "view", "compare")


@dataclass(frozen=True)
class LinkState:
    """Where a tab is: the run, the frame, the 3D view and the compared runs."""

    run: str | None = None
    frame: int | None = None
    view: str | None = None
    compare: tuple[str, ...] = ()

    def query(self) -> dict[str, str]:
        out = {}
        if self.run is not None:
            out["run"] = self.run
        if self.frame is not None:
            out["frame"] = str(self.frame)
        if self.view is not None:
            out["view"] = self.view
        if self.compare:
            out["compare"] = ",".join(self.compare)
        return out


def parse_link(url: str, run_ids: list[str], views: tuple[str, ...]) -> LinkState:
    """The state a link (a URL or just its ``?query``) asks for; unknown runs and views, and
    frames that are not whole numbers >= 0, are dropped (a hand-edited link opens the default
    instead of failing)."""
    query = parse_qs(urlsplit(url.strip()).query)

    def first(key: str) -> str | None:
        values = query.get(key)
        return values[0].strip() if values else None

    run = first("run")
    run = run if run in run_ids else None
    frame = first("frame")
    frame = int(frame) if frame is not None and frame.isdigit() else None
    view = first("view")
    view = view if view in views else None
    compare = tuple(c for c in (first("compare") or "").split(",")
                    if c in run_ids and c != run)
    return LinkState(run, frame, view, compare)


def unknown_runs(url: str, run_ids: list[str]) -> list[str]:
    """The runs a link names (``run`` and ``compare``) that are not served here, in order."""
    query = parse_qs(urlsplit(url.strip()).query)
    named = [*query.get("run", [])[:1], *(query.get("compare", [""])[0].split(","))]
    return [r.strip() for r in named if r.strip() and r.strip() not in run_ids]


def link_url(base: str, state: LinkState, tab: str | None = None) -> str:
    """``base`` (the page's address without its query) with the state's query."""
    query = state.query()
    if tab:
        query["tab"] = tab
    return base.split("?")[0] + ("?" + urlencode(query, safe=",") if query else "")


_CLIENT_JS = """
(() => {
  const token = %(token)s, tabs = %(tabs)s;
  const setInput = (el, value) => {
    const setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    setter.call(el, value);
    el.dispatchEvent(new Event("input", { bubbles: true }));
  };
  const poll = (find, act, tries) => {
    const found = find();
    if (found) act(found);
    else if (tries > 0) setTimeout(() => poll(find, act, tries - 1), 100);
  };
  poll(() => Array.from(document.querySelectorAll("input")).find((e) => e.value === token),
       (el) => setInput(el, window.location.href), 300);
  const wanted = new URLSearchParams(window.location.search).get("tab");
  window.gpdmgraphOpenTab = () => {
    if (!tabs.includes(wanted)) return;
    poll(() => Array.from(document.querySelectorAll("[role=tab]"))
                 .find((e) => e.textContent.trim() === wanted),
         (el) => {
           // Mantine's tabs switch on the pointer's press, not on a bare click() event
           for (const kind of ["pointerdown", "mousedown", "pointerup", "mouseup", "click"]) {
             const Kind = kind.startsWith("pointer") ? PointerEvent : MouseEvent;
             el.dispatchEvent(new Kind(kind, { bubbles: true, cancelable: true, button: 0 }));
           }
         }, 300);
  };
  document.addEventListener("click", (event) => {
    const tab = event.target.closest && event.target.closest("[role=tab]");
    const name = tab && tab.textContent.trim();
    if (!tabs.includes(name)) return;
    const params = new URLSearchParams(window.location.search);
    params.set("tab", name);
    window.history.replaceState(null, "", "?" + params.toString());
  }, true);
  window.gpdmgraphSetState = (state) => {
    const params = new URLSearchParams(window.location.search);
    for (const key of %(keys)s) {
      if (state[key] === undefined) params.delete(key); else params.set(key, state[key]);
    }
    window.history.replaceState(null, "", "?" + params.toString().replace(/%%2C/g, ","));
  };
})();
"""


class LinkPanel:
    """The Link box, reading the page's link on connect and writing the state back."""

    def __init__(self, ctx: Context, apply: Callable[[LinkState], None],
                 current: Callable[[], LinkState], run_ids: Callable[[], list[str]],
                 views: tuple[str, ...]):
        self.ctx = ctx
        self.apply = apply
        self.current = current
        self.run_ids = run_ids
        self.views = views
        self._token = "link:" + secrets.token_hex(8)
        self._base: str | None = None     # the page's address, once the tab told it
        self._written: LinkState | None = None
        self._shown = ""
        self.box = ctx.gui.add_text("Link", self._token, hint="this view's address: copy it, "
                                    "or paste a link here to go there")
        self.box.on_update(lambda _: self._edited())
        self.notify: Callable[[str, str], object] | None = getattr(
            ctx.target, "add_notification", None)
        """Tells the tab something in a notification (title, body)."""
        self.opened: LinkState | None = None
        """The state the page's link asked for, once it arrived."""
        self._started = False
        self._early: str | None = None    # the page's link, if it came before start()
        if hasattr(ctx.target, "client_id"):
            run_javascript(ctx.target, _CLIENT_JS % {
                "token": json.dumps(self._token), "tabs": json.dumps(list(TABS)),
                "keys": json.dumps(list(STATE_KEYS))})
            threading.Thread(target=self._writer, name="gpdmgraph-link", daemon=True).start()

    def start(self) -> None:
        """Apply links from now on (the tab's panels are built); one that came earlier is
        applied now."""
        self._started = True
        if self._early is not None:
            self._edited()

    def _edited(self) -> None:
        value = str(self.box.value)
        if value == self._shown or value == self._token:
            return    # our own write coming back
        if not self._started:
            self._early = value
            return
        state = parse_link(value, self.run_ids(), self.views)
        if self._base is None:
            self._base = value.split("?")[0] if "://" in value else ""
            self.opened = state
        self.apply(state)
        missing = unknown_runs(value, self.run_ids())
        if missing and self.notify is not None:
            # the link opened the default run without a word: a run renamed or deleted since
            # the link was shared looked like the link showing another run
            shown = self.current().run
            self.notify("Run not found", f"The link names {', '.join(map(repr, missing))}, "
                        "which this app does not serve (no such run in its data folder)"
                        + (f"; showing {shown!r}." if shown else "."))
        if self.opened is state:
            # the tab the link names, clicked once the panels the link asked for are built
            run_javascript(self.ctx.target, "window.gpdmgraphOpenTab && "
                           "window.gpdmgraphOpenTab();")
        self._written = None      # write the state that results, even if it equals the last

    def _writer(self) -> None:
        while not self.ctx.stop.wait(WRITE_EVERY_S):
            if self._base is None:
                continue
            state = self.current()
            if state == self._written:
                continue
            self._written = state
            run_javascript(self.ctx.target, "window.gpdmgraphSetState && "
                           f"window.gpdmgraphSetState({json.dumps(state.query())});")
            self._shown = link_url(self._base, state)
            self.box.value = self._shown
