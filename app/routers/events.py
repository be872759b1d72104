"""``/api/events``: annotations, runs and jobs as they change, as server-sent events.

Each event is ``event: <topic>``, ``id: <epoch>-<n>`` and ``data: <json>`` (the
:class:`~app.events.Event` as a dict). A page that reconnects sends ``Last-Event-ID`` (browsers'
EventSource does) and gets what it missed, as far as the hub keeps it; after a restart (another
epoch) it gets everything the new hub kept. ``?topics=annotations,jobs`` keeps only those.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import StreamingResponse

from app.events import TOPICS, Event, EventHub
from app.routers.deps import State

router = APIRouter(prefix="/api/events", tags=["events"])

KEEP_ALIVE_S = 15.0
"""A comment line this often keeps proxies and the browser from dropping a quiet stream."""
POLL_S = 0.5
"""How often a quiet stream looks whether the server is stopping."""


def sse(hub: EventHub, event: Event) -> str:
    """One event in the text/event-stream format."""
    return (f"event: {event.topic}\nid: {hub.epoch}-{event.id}\n"
            f"data: {json.dumps(event.to_dict())}\n\n")


def resume_after(hub: EventHub, last_event_id: str) -> int:
    """The event number a stream starts after: the one the page saw last when it was this
    hub's, 0 (everything kept) when it was another's, the latest when the page is new."""
    if not last_event_id:
        return hub.last_id
    epoch, _, number = last_event_id.partition("-")
    return int(number) if epoch == hub.epoch and number.isdigit() else 0


@router.get("", response_class=StreamingResponse, responses={200: {
    "content": {"text/event-stream": {}},
    "description": "a stream of events: annotations, runs, jobs"}})
async def events(request: Request, state: State,
                 topics: str | None = Query(None, description="comma-separated topics "
                                                              f"({', '.join(TOPICS)}); all when "
                                                              "absent")) -> StreamingResponse:
    """Follow annotations, runs and jobs as they change (server-sent events)."""
    wanted = set(TOPICS) if not topics else {t.strip() for t in topics.split(",") if t.strip()}
    unknown = wanted - set(TOPICS)
    if unknown:
        raise HTTPException(422, f"unknown topic(s) {sorted(unknown)}; known: {list(TOPICS)}")
    after = resume_after(state.events, request.headers.get("last-event-id", ""))
    return StreamingResponse(_stream(state.events, wanted, after), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


async def _stream(hub: EventHub, wanted: set[str], after: int) -> AsyncIterator[str]:
    loop = asyncio.get_running_loop()
    queue: asyncio.Queue[Event] = asyncio.Queue()

    def deliver(event: Event) -> None:
        if event.topic in wanted:
            try:
                loop.call_soon_threadsafe(queue.put_nowait, event)
            except RuntimeError:  # the loop has closed (server stopping)
                pass

    unsubscribe = hub.subscribe(deliver)
    try:
        yield f"retry: 2000\nid: {hub.epoch}-{after}\n\n"
        # Events published on two threads at once can reach the queue out of their order:
        # skip only what the history replayed (or what came before ``after``), never an
        # event because a later-numbered one went out first.
        replayed: set[int] = set()
        for event in hub.since(after):
            if event.topic in wanted:
                replayed.add(event.id)
                yield sse(hub, event)
        quiet = 0.0
        while not hub.closed:
            try:
                event = await asyncio.wait_for(queue.get(), POLL_S)
            except TimeoutError:
                quiet += POLL_S
                if quiet >= KEEP_ALIVE_S:
                    quiet = 0.0
                    yield ": keep-alive\n\n"
                continue
            quiet = 0.0
            if event.id > after and event.id not in replayed:
                yield sse(hub, event)
    finally:
        unsubscribe()
