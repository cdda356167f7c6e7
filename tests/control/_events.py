"""A thread-safe record of the MissionEvents one robot publishes, for tests that drive an AgentNode on a bus."""

from __future__ import annotations

import threading

from transport import Bus, keys, messages


class EventLog:
    """Subscribes ``bus`` to ``robot_id``'s events and keeps them in arrival order."""

    def __init__(self, bus: Bus, robot_id: str) -> None:
        self._lock = threading.Lock()
        self._events: list[messages.MissionEvent] = []
        bus.subscribe(keys.topic_key(robot_id, "events"), self._on_event)

    def _on_event(self, _rid: str, m: messages.WireMessage) -> None:
        assert isinstance(m, messages.MissionEvent)
        with self._lock:
            self._events.append(m)

    def all(self) -> list[messages.MissionEvent]:
        with self._lock:
            return list(self._events)

    def statuses(self, mission_id: str) -> list[str]:
        return [e.status for e in self.all() if e.mission_id == mission_id]
