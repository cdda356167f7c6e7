"""SSE at /api/v1/events: what a browser sees live, and what a slow client may lose (telemetry only)."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import httpx
import pytest

from server.hub import EventHub

from .harness import OPERATOR_TOKEN, VIEWER_TOKEN, wait_for


class SseReader:
    """Reads an SSE stream on a thread into a list of (event, data) pairs."""

    def __init__(self, url: str, token: str) -> None:
        self.events: list[tuple[str, dict]] = []
        self.status: int | None = None
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, args=(url, token), daemon=True)
        self._t.start()

    def _run(self, url: str, token: str) -> None:
        with httpx.stream("GET", url, headers={"Authorization": f"Bearer {token}"}, timeout=30) as r:
            self.status = r.status_code
            kind = None
            for line in r.iter_lines():
                if self._stop.is_set():
                    return
                if line.startswith("event: "):
                    kind = line[7:]
                elif line.startswith("data: ") and kind:
                    self.events.append((kind, json.loads(line[6:])))
                    kind = None

    def of(self, kind: str) -> list[dict]:
        return [d for k, d in self.events if k == kind]

    def close(self) -> None:
        self._stop.set()


def test_sse_requires_a_token(fleet_server):
    srv, _ = fleet_server
    assert httpx.get(srv.url + "/api/v1/events", timeout=5).status_code == 401


def test_sse_streams_robot_mission_detection_and_verdict_events(fleet_server):
    srv, _ = fleet_server
    reader = SseReader(srv.url + "/api/v1/events", VIEWER_TOKEN)
    try:
        wait_for(lambda: reader.of("robot"), 10, what="initial robot events")
        with srv.client(OPERATOR_TOKEN) as op:
            wait_for(lambda: op.get("/api/v1/robots/robot-0").json()["mission_id"] is None, 15, what="idle")
            m = op.post("/api/v1/robots/robot-0/missions", json={"target": "Mug"}).json()

            def finished():
                return [d for d in reader.of("mission") if d["mission"]["id"] == m["id"] and
                        d["mission"]["status"] == "succeeded"]  # fmt: skip

            wait_for(finished, 20, what="mission succeeded over SSE")
        mission_events = [
            d["event"]["event"] for d in reader.of("mission") if d["mission"]["id"] == m["id"] and d["event"]
        ]
        assert (
            mission_events[0] == "accepted"
            and mission_events[-1] == "finished"
            and "rejected" in mission_events
        )
        dets = [d for d in reader.of("detection") if d["mission_id"] == m["id"]]
        assert sorted(x["det_id"] for d in dets for x in d["detections"]) == [1, 2]
        verdicts = [v for v in reader.of("verdict") if v["mission_id"] == m["id"]]
        assert [v["verdict"] for v in verdicts] == ["disagree", "agree"] and verdicts[1]["crop_url"]
        states = [r for r in reader.of("robot") if r["id"] == "robot-0"]
        assert len(states) > 5 and any(r["mission_id"] == m["id"] for r in states)
    finally:
        reader.close()


def test_slow_client_loses_only_telemetry_and_never_slows_others():
    async def scenario() -> None:
        hub = EventHub(asyncio.get_running_loop(), telemetry_limit=16, mission_limit=10_000)
        slow, fast = hub.subscribe(), hub.subscribe()
        got_fast: list[tuple[str, str]] = []
        t0 = time.perf_counter()
        for i in range(5000):
            hub.publish("robot", {"id": f"r{i % 3}", "step": i})
            hub.publish("detection", {"i": i})
            if i % 10 == 0:
                hub.publish("mission", {"mission": {"id": "m"}, "seq": i})
            if i % 100 == 0:
                got_fast += await fast.next_batch(0.1) or []
        publish_s = time.perf_counter() - t0
        got_fast += await fast.next_batch(0.1) or []
        got_slow = await slow.next_batch(0.1) or []
        # The slow client got every mission event, in order, and a bounded amount of telemetry.
        missions = [json.loads(d)["seq"] for k, d in got_slow if k == "mission"]
        assert missions == list(range(0, 5000, 10))
        telemetry = [k for k, _ in got_slow if k != "mission"]
        assert len(telemetry) <= 16 + 3
        # Robot states coalesce to the newest per robot.
        robots = [json.loads(d) for k, d in got_slow if k == "robot"]
        assert {r["id"]: r["step"] for r in robots} == {"r0": 4998, "r1": 4999, "r2": 4997}
        assert hub.stats.dropped_telemetry > 4000 and hub.stats.coalesced > 0
        # The fast reader was served throughout and saw every mission event too.
        assert [json.loads(d)["seq"] for k, d in got_fast if k == "mission"] == list(range(0, 5000, 10))
        assert publish_s < 2.0
        hub.close()
        assert await slow.next_batch(0.1) is None

    asyncio.run(scenario())


def test_client_too_far_behind_on_mission_events_is_disconnected_not_silently_trimmed():
    async def scenario() -> None:
        hub = EventHub(asyncio.get_running_loop(), telemetry_limit=8, mission_limit=50)
        sub = hub.subscribe()
        for i in range(60):
            hub.publish("mission", {"seq": i})
        assert sub.closed and await sub.next_batch(0.1) is None
        assert hub.stats.disconnected_slow == 1 and hub.subscriber_count == 0

    asyncio.run(scenario())


@pytest.mark.parametrize("n_clients", [20])
def test_many_sse_clients_all_receive_live_events(fleet_server, n_clients):
    srv, _ = fleet_server
    readers = [SseReader(srv.url + "/api/v1/events", VIEWER_TOKEN) for _ in range(n_clients)]
    try:
        wait_for(lambda: all(r.status == 200 for r in readers), 10, what="all streams open")
        # Every client keeps receiving live robot telemetry.
        base = [len(r.of("robot")) for r in readers]
        wait_for(lambda: all(len(r.of("robot")) > b + 3 for r, b in zip(readers, base, strict=True)), 10,
                 what="live robot events on every stream")  # fmt: skip
    finally:
        for r in readers:
            r.close()
