"""Per-key state the bus resolves once and reuses on every message, and its exit hook.

``Route`` (one robot and message type: key, declared publisher, seq counter, snapshot recorder), ``QueryKey`` (a
queryable key with its request and reply types), ``Topic`` (a received key: robot and message type),
``Latest`` (what the bus last published per robot, for snapshots), ``with_header`` (the fast copy that stamps
``robot_id`` and ``seq``) and ``close_at_exit``. Split from ``transport.bus`` so the facade stays one concept.
"""

from __future__ import annotations

import atexit
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from transport import messages
from transport.mapstream import MapTileCache
from transport.messages import WireMessage

PUT = zenoh.SampleKind.PUT


class Latest:
    """What this bus last published for one robot, to answer snapshot requests."""

    def __init__(self) -> None:
        self.state: messages.RobotState | None = None
        self.frontiers: messages.Frontiers | None = None
        self.path: messages.Path | None = None
        self.map = MapTileCache()

    def recorder(self, cls: type[WireMessage]) -> Callable[[Any], None] | None:
        """The function that records a published message of this type, or None if snapshots skip it."""
        if cls is messages.RobotState:
            return lambda m: setattr(self, "state", m)
        if cls is messages.MapUpdate:
            return self.map.apply
        if cls is messages.Frontiers:
            return lambda m: setattr(self, "frontiers", m)
        if cls is messages.Path:
            return lambda m: setattr(self, "path", m)
        return None


def close_at_exit(bus: Any) -> None:
    """Close ``bus`` (anything with ``close()``) when the interpreter exits, even if its owner forgot to.

    zenoh-python runs callbacks on non-daemon Python threads, and the interpreter joins those *before* running
    ``atexit`` handlers: an open session would hang the exit. ``threading._register_atexit`` (what
    ``concurrent.futures`` uses) runs before that join. A weak reference keeps the hook from holding the bus.
    """
    ref = weakref.ref(bus)

    def hook() -> None:
        b = ref()
        if b is not None:
            b.close()

    register = getattr(threading, "_register_atexit", None)
    try:
        if register is None:
            raise RuntimeError("no threading._register_atexit")
        register(hook)
    except RuntimeError:  # interpreter already shutting down, or another Python: fall back
        atexit.register(hook)


def with_header(msg: WireMessage, robot_id: str, seq: int) -> WireMessage:
    """``msg.model_copy(update={"robot_id": ..., "seq": ...})``, about 1 µs faster: the same shallow copy
    (both values were validated by the caller), without model_copy's generic update handling."""
    sent = _new(type(msg))
    values = msg.__dict__.copy()
    values["robot_id"] = robot_id
    values["seq"] = seq
    _set(sent, "__dict__", values)
    _set(sent, "__pydantic_fields_set__", msg.__pydantic_fields_set__ | _HEADER_FIELDS)
    _set(sent, "__pydantic_extra__", None)  # extra="forbid": never any
    _set(sent, "__pydantic_private__", None)  # no private attributes on wire messages
    return sent


_new = object.__new__
_set = object.__setattr__


_HEADER_FIELDS = frozenset({"robot_id", "seq"})


@dataclass(frozen=True, slots=True)
class Topic:
    """A received topic key, resolved once: whose it is and which message type belongs there."""

    robot_id: str
    channel: str
    cls: type[WireMessage]


@dataclass
class Counter:
    """The last ``seq`` sent on one key."""

    seq: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)


@dataclass(frozen=True, slots=True)
class QueryKey:
    """A queryable key and its request and reply types, resolved once per (robot, name)."""

    key: str
    ke: zenoh.KeyExpr
    """``key`` parsed once: building a KeyExpr from a string costs about 0.6 µs a call."""
    req_cls: type[WireMessage]
    rep_cls: type[WireMessage]


@dataclass
class Route:
    """Everything publish() needs for one (robot, message type), resolved once."""

    key: str
    pub: Any
    record: Callable[[Any], None] | None
    """Keeps what snapshots answer with (``Latest``), for the types they include."""
    keep_last: bool
    seq: int = 0
    published: int = 0
    """Messages put on this route (counted under ``lock``; ``Bus.stats`` sums them)."""
    lock: threading.Lock = field(default_factory=threading.Lock)
