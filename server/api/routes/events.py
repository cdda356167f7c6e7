"""``GET /api/v1/events``: server-sent events ``robot``, ``mission``, ``detection``, ``verdict``.

A new stream starts with one ``robot`` event per known robot, then live events. See ``server.hub`` for what a
slow client loses (telemetry only) and what it never loses (mission events and verdicts).
"""

import json
from collections.abc import AsyncIterable

from fastapi import APIRouter
from fastapi.sse import EventSourceResponse, ServerSentEvent

from ...deps import ContextDep, CurrentUser

router = APIRouter(prefix="/api/v1", tags=["events"])


@router.get("/events", response_class=EventSourceResponse)
async def events(ctx: ContextDep, _user: CurrentUser) -> AsyncIterable[ServerSentEvent]:
    sub = ctx.hub.subscribe()
    try:
        yield ServerSentEvent(comment="drnav events", retry=2000)
        for robot in ctx.fleet.list():
            yield ServerSentEvent(raw_data=json.dumps(robot, separators=(",", ":")), event="robot")
        while True:
            batch = await sub.next_batch(timeout_s=ctx.settings.sse_ping_s)
            if batch is None:
                return
            if not batch:
                yield ServerSentEvent(comment="ping")
                continue
            for kind, data in batch:
                yield ServerSentEvent(raw_data=data, event=kind)
    finally:
        ctx.hub.unsubscribe(sub)
