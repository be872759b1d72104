"""The Jobs tab: the background jobs (training, rendering, tracking, exports, an upload's
conversion), whoever started them (the jobs page, another tab, a script), with their state,
progress and end, as the app's event feed (:mod:`app.events`) announces them.

Copies of a job arrive from the feed and from a listing (when the tab opens, or every
:data:`~app.gui.WATCH_EVERY_S` without a feed); the copy of higher ``revision`` wins, as on the
REST jobs page (:func:`keep_newer`). A finished tracking job links to its run (in this scene and
on the REST runs page), an export to its file, a failed one says why in one line.
"""

from __future__ import annotations

import html
import threading
from urllib.parse import quote

from app.panels import Context

SHOWN = 8
"""How many jobs the tab lists (the newest); the REST jobs page has all of them."""
MESSAGE_CHARS = 140
"""A longer message or error is cut there (the whole of it is the row's tooltip)."""
STATE_RGB = {"queued": "#6b7280", "running": "#2563eb", "done": "#15803d",
             "failed": "#b91c1c", "cancelled": "#92400e"}


def keep_newer(copies: dict[str, dict], job: dict) -> bool:
    """Keep ``job`` in ``copies`` (by id) unless a copy at least as new is held there;
    returns whether it was kept."""
    held = copies.get(job["id"])
    if held is not None and not job["revision"] > held["revision"]:
        return False
    copies[job["id"]] = job
    return True


def _link(href: str, text: str) -> str:
    return f'<a href="{html.escape(href, quote=True)}" target="_top">{html.escape(text)}</a>'


def _outcome(job: dict, api_url: str) -> str:
    """What a job's end links to (its run, its file) or why it failed."""
    if job["error"]:
        text = job["error"]
        short = text if len(text) <= MESSAGE_CHARS else text[:MESSAGE_CHARS - 1] + "…"
        return (f'<span style="color:{STATE_RGB["failed"]}" '
                f'title="{html.escape(text, quote=True)}">{html.escape(short)}</span>')
    result = job["result"] or {}
    api = api_url.rstrip("/")
    parts = []
    if result.get("run") and job["kind"] != "overlay":
        run = result["run"]
        parts += [_link(f"?run={quote(run)}", f"open run {run}"),
                  _link(result.get("url") or f"{api}/?run={quote(run)}", "runs page")]
    if result.get("download"):
        parts.append(_link(result.get("url") or api + result["download"], "download video"))
    if result.get("model"):
        parts.append(f"model {html.escape(result['model'])} · "
                     + _link(f"{api}/jobs?kind=track&model={quote(result['model'])}",
                             "track with it"))
    if result.get("bundle"):
        parts.append(f"capture {html.escape(result['bundle'])} · "
                     + _link(f"{api}/jobs?kind=track&bundle={quote(result['bundle'])}",
                             "track it"))
    if job["kind"] == "convert" and result.get("path"):  # an uploaded .avi or .mov, now .mp4
        fps = result.get("fps")
        fps = f"{fps:g}" if isinstance(fps, (int, float)) else fps  # 25, as the jobs page says
        parts.append(html.escape(f"video {result['path']} ({result.get('frames')} frames at "
                                 f"{fps} fps, from {result.get('converted_from')})"))
    return " · ".join(parts)


def jobs_table(jobs: list[dict], api_url: str, shown: int = SHOWN) -> str:
    """HTML of the newest ``shown`` jobs: kind, state, a progress bar, the message, and what
    the end links to; a link to the REST jobs page for the rest and to start one."""
    api = api_url.rstrip("/")
    everything = _link(f"{api}/jobs", "jobs page")
    if not jobs:
        return (f'<div style="font-size:12px">No jobs yet: start one (training, rendering, '
                f"tracking) on the {everything}.</div>")
    newest = sorted(jobs, key=lambda j: j["created"], reverse=True)[:shown]
    rows = []
    for job in newest:
        color = STATE_RGB.get(job["state"], "#000")
        percent = round(100 * float(job["progress"]))
        bar = (f'<div style="width:60px;height:6px;background:#e5e7eb;display:inline-block">'
               f'<div style="width:{percent}%;height:6px;background:{color}"></div></div>')
        message = job["message"] if job["state"] in ("queued", "running") else ""
        rows.append(
            f'<tr data-job="{html.escape(job["id"])}" data-state="{html.escape(job["state"])}">'
            f"<td>{html.escape(job['kind'])}</td>"
            f'<td style="color:{color};font-weight:600">{html.escape(job["state"])}</td>'
            f"<td>{bar} {percent}%</td></tr>"
            f'<tr><td colspan="3" style="padding-bottom:6px">{html.escape(message)}'
            f"{_outcome(job, api_url)}</td></tr>")
    more = len(jobs) - len(newest)
    footer = (f"{more} more on the {everything}" if more > 0
              else f"start or cancel jobs on the {everything}")
    return ('<div style="font-size:12px"><table style="width:100%;border-collapse:collapse">'
            + "".join(rows) + f"</table><div>{footer}</div></div>")


class JobsPanel:
    """The jobs of the app, kept current from the event feed."""

    def __init__(self, ctx: Context):
        self.ctx = ctx
        self.table = ctx.gui.add_html(jobs_table([], ctx.api_url))
        self._copies: dict[str, dict] = {}
        self._lock = threading.Lock()
        self._shown: str | None = None

    def take(self, job: dict) -> bool:
        """A job's copy from the event feed (any thread); whether it was newer."""
        with self._lock:
            return keep_newer(self._copies, job)

    def reload(self) -> None:
        """Merge in the manager's listing (when the tab opens; without a feed, every look)."""
        if self.ctx.jobs is None:
            return
        for job in self.ctx.jobs.snapshots():
            self.take(job)

    def refresh(self) -> bool:
        """Draw the jobs as they are now; returns whether what the tab shows changed."""
        with self._lock:
            content = jobs_table(list(self._copies.values()), self.ctx.api_url)
        if content == self._shown:
            return False
        self._shown = content
        self.table.content = content
        return True
