"""MapFollower: an exact, live copy of robots' maps on the receiving side.

It subscribes to ``drnav/<robot>/map`` and applies every update to one ``MapStreamDecoder`` per robot. When
a decoder reports a gap (late join, missed or bad update, publisher restart), it asks that robot's
``snapshot`` queryable for a keyframe, at most once per ``retry_interval_s``, then replays the deltas that
arrived meanwhile, so it converges without waiting for the next periodic keyframe.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable

from transport import keys, messages
from transport.bus import Bus
from transport.errors import BusError
from transport.mapstream import MapStreamDecoder

log = logging.getLogger(__name__)

MapCallback = Callable[[str, MapStreamDecoder], None]
"""``callback(robot_id, decoder)`` after each applied update; read the grids there, under no lock of ours."""


class MapFollower:
    """Follow the map of one robot (``robot_id``) or of every robot (``None``)."""

    def __init__(
        self,
        bus: Bus,
        robot_id: str | None = None,
        on_update: MapCallback | None = None,
        *,
        snapshot_timeout_s: float = 1.0,
        retry_interval_s: float = 1.0,
        replay_depth: int = 256,
    ) -> None:
        self._bus = bus
        self._on_update = on_update
        self._timeout_s = snapshot_timeout_s
        self._retry_s = retry_interval_s
        self._replay_depth = replay_depth
        self._lock = threading.Lock()
        self._decoders: dict[str, MapStreamDecoder] = {}
        self._recent: dict[str, deque[messages.MapUpdate]] = {}
        self._wanted: set[str] = set()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self.snapshots = 0
        """Keyframes fetched through the snapshot queryable."""
        key_expr = keys.all_robots("map") if robot_id is None else keys.topic_key(robot_id, "map")
        if robot_id is not None:
            self._wanted.add(robot_id)
        self._thread = threading.Thread(target=self._fetch_loop, name=f"drnav-follow:{key_expr}", daemon=True)
        self._thread.start()
        self._sub = bus.subscribe(key_expr, self._on_map, queue_size=1024, history=False)

    def decoder(self, robot_id: str) -> MapStreamDecoder | None:
        """The decoder holding ``robot_id``'s map, or None if nothing arrived yet."""
        with self._lock:
            return self._decoders.get(robot_id)

    def robots(self) -> list[str]:
        with self._lock:
            return sorted(self._decoders)

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        self._sub.close()
        if threading.current_thread() is not self._thread:
            self._thread.join(self._timeout_s + 1.0)

    def __enter__(self) -> MapFollower:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _on_map(self, robot_id: str, msg: messages.WireMessage) -> None:
        assert isinstance(msg, messages.MapUpdate)
        with self._lock:
            dec = self._decoders.setdefault(robot_id, MapStreamDecoder())
            recent = self._recent.setdefault(robot_id, deque(maxlen=self._replay_depth))
            if msg.kind == "keyframe":
                recent.clear()
            recent.append(msg)
            res = dec.apply(msg)
            if res.needs_keyframe:
                self._wanted.add(robot_id)
                self._wake.set()
        if res.applied and self._on_update is not None:
            self._on_update(robot_id, dec)

    def _fetch_loop(self) -> None:
        last_try: dict[str, float] = {}
        while not self._stop.is_set():
            self._wake.wait(timeout=0.25)
            self._wake.clear()
            with self._lock:
                wanted = sorted(self._wanted)
            for rid in wanted:
                if self._stop.is_set():
                    return
                now = time.monotonic()
                if now - last_try.get(rid, -1e9) < self._retry_s:
                    continue
                last_try[rid] = now
                self._fetch(rid)

    def _fetch(self, robot_id: str) -> None:
        try:
            reply = self._bus.request(
                robot_id, "snapshot", messages.SnapshotRequest(), timeout_s=self._timeout_s
            )
        except BusError as e:
            log.debug("snapshot from %s failed: %s", robot_id, e)
            return
        if reply.map is None:
            return
        with self._lock:
            dec = self._decoders.setdefault(robot_id, MapStreamDecoder())
            res = dec.apply(reply.map)
            # Deltas that arrived after the snapshot was taken continue from its seq.
            for upd in list(self._recent.get(robot_id, ())):
                if upd.kind == "delta" and upd.seq > dec.last_seq:
                    dec.apply(upd)
            if not dec.needs_keyframe:
                self._wanted.discard(robot_id)
            self.snapshots += 1
        if res.applied and self._on_update is not None:
            self._on_update(robot_id, dec)
