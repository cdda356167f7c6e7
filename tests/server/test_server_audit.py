"""The mission audit: a mission whose final event never arrives still ends, from its robot's own state.

Unit tests drive ``MissionAudit`` with a real SQLite store, the real fleet table and a stepped clock; the
end-to-end tests run the real server against robot processes on real Zenoh whose final event is late or lost.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from server.audit import MissionAudit
from server.fleet import Fleet
from server.store import SOURCE_ROBOT_STATE, Store
from transport.messages import MissionEvent, RobotState

from .harness import AgentProcess, ServerProcess, wait_for, wait_robot_online

GRACE_S = 5.0


class Clock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s


@pytest.fixture
def rig(tmp_path) -> Iterator[tuple[Store, Fleet, MissionAudit, Clock]]:
    store = Store(tmp_path / "audit.db")
    # Staleness is real time in the fleet table; a long bound keeps it out of the unit tests' way.
    fleet = Fleet(stale_after_s=3600)
    clock = Clock()

    def finish(mission_id: str, status: str, detail: str, source: str):
        return store.finish_mission(mission_id, status, {"event": status, "detail": detail, "source": source})

    audit = MissionAudit(store, fleet, finish, grace_s=GRACE_S, clock=clock)
    fleet.on_alive("r1", True)
    yield store, fleet, audit, clock
    store.close()


def state(mission_id: str | None, status: str | None) -> RobotState:
    return RobotState(x_m=0.0, y_m=0.0, yaw_rad=0.0, mission_id=mission_id, mission_status=status)


def test_a_state_reporting_the_end_finishes_the_mission_with_its_status_after_the_grace(rig):
    store, fleet, audit, clock = rig
    m = store.create_mission("r1", "Mug", None)
    fleet.on_state("r1", state(m["id"], "exploring"))
    assert audit.check() == [] and store.get_mission(m["id"])["status"] == "accepted"
    fleet.on_state("r1", state(m["id"], "succeeded"))
    assert audit.check() == []  # the final event may still be on its way
    clock.t_s += GRACE_S - 0.1
    assert audit.check() == [] and store.get_mission(m["id"])["status"] == "accepted"
    clock.t_s += 0.1
    (done,) = audit.check()
    assert done["id"] == m["id"] and done["status"] == "succeeded"
    assert done["result"].get("source") == SOURCE_ROBOT_STATE and "final event" in done["result"]["detail"]
    assert store.active_missions() == [] and audit.ended == 1


def test_a_robot_that_reports_no_mission_or_another_interrupts_it(rig):
    store, fleet, audit, clock = rig
    a = store.create_mission("r1", "Mug", None)
    fleet.on_state("r1", state(None, None))
    audit.check()
    clock.t_s += GRACE_S
    (done,) = audit.check()
    assert done["id"] == a["id"] and done["status"] == "interrupted"
    assert "no mission" in done["result"]["detail"]
    b = store.create_mission("r1", "Cup", None)
    fleet.on_state("r1", state("m-other", "exploring"))
    audit.check()
    clock.t_s += GRACE_S
    (done,) = audit.check()
    assert done["id"] == b["id"] and done["status"] == "interrupted" and "m-other" in done["result"]["detail"]


def test_a_state_that_has_the_mission_running_again_restarts_the_grace(rig):
    store, fleet, audit, clock = rig
    m = store.create_mission("r1", "Mug", None)
    fleet.on_state("r1", state(None, None))  # e.g. accepted, not yet started
    audit.check()
    clock.t_s += GRACE_S - 1
    fleet.on_state("r1", state(m["id"], "exploring"))
    audit.check()
    fleet.on_state("r1", state(None, None))
    audit.check()
    clock.t_s += GRACE_S - 1  # disagreed for longer than the grace in all, but not without a break
    assert audit.check() == [] and store.get_mission(m["id"])["status"] == "accepted"
    clock.t_s += 1
    assert [d["id"] for d in audit.check()] == [m["id"]]


def test_offline_robots_states_from_before_they_came_up_and_a_zero_grace_end_nothing(rig, tmp_path):
    store, fleet, audit, clock = rig
    m = store.create_mission("r1", "Mug", None)
    fleet.on_state("r1", state(None, None))
    fleet.on_alive("r1", False)  # liveliness, not the audit, ends a lost robot's mission
    audit.check()
    clock.t_s += 10 * GRACE_S
    assert audit.check() == []
    fleet.on_alive("r1", True)  # back up: the state it held is from before, not evidence
    audit.check()
    clock.t_s += 10 * GRACE_S
    assert audit.check() == [] and store.get_mission(m["id"])["status"] == "accepted"
    off = MissionAudit(store, fleet, audit.finish, grace_s=0, clock=clock)
    fleet.on_state("r1", state(None, None))
    off.check()
    clock.t_s += 10 * GRACE_S
    assert off.check() == [] and store.get_mission(m["id"])["status"] == "accepted"


def test_a_stale_robot_is_not_judged(tmp_path):
    store = Store(tmp_path / "s.db")
    fleet = Fleet(stale_after_s=0.001)
    clock = Clock()
    audit = MissionAudit(store, fleet, lambda *a: pytest.fail("finished a stale robot's mission"), 1.0, clock)
    fleet.on_alive("r1", True)
    m = store.create_mission("r1", "Mug", None)
    fleet.on_state("r1", state(None, None))
    wait_for(lambda: fleet.live_state("r1") is None, 5, what="the robot going stale")
    audit.check()
    clock.t_s += 100
    assert audit.check() == [] and store.get_mission(m["id"])["status"] == "accepted"
    store.close()


def event(mission_id: str, seq: int, status: str, detail: str = "") -> MissionEvent:
    return MissionEvent(
        mission_id=mission_id, seq=seq, event=status, status=status, target="Mug", detail=detail
    )


def test_the_robots_late_final_event_replaces_an_end_read_from_its_state_but_not_a_servers(rig):
    store, _fleet, _audit, _clock = rig
    a = store.create_mission("r1", "Mug", None)
    store.add_event("r1", event(a["id"], 1, "exploring"))
    ended = store.finish_mission(
        a["id"], "interrupted", {"detail": "from state", "source": SOURCE_ROBOT_STATE}
    )
    _, changed = store.add_event("r1", event(a["id"], 2, "succeeded", "target confirmed by the validator"))
    assert changed is not None and changed["status"] == "succeeded"
    assert changed["result"]["detail"] == "target confirmed by the validator"
    assert changed["ended_ns"] == ended["ended_ns"]  # it ended when the server saw it end
    # a server decision (e-stop, robot lost, cancel) stays final
    b = store.create_mission("r1", "Mug", None)
    store.finish_mission(b["id"], "interrupted", {"detail": "e-stop engaged", "source": "server"})
    _, changed = store.add_event("r1", event(b["id"], 3, "succeeded"))
    assert changed is None and store.get_mission(b["id"])["status"] == "interrupted"


# ------------------------------------------------------------------ end to end


@pytest.fixture(scope="module")
def audited_server(tmp_path_factory) -> Iterator[tuple[ServerProcess, dict[str, AgentProcess]]]:
    tmp = tmp_path_factory.mktemp("audit")
    s = ServerProcess(tmp, viser=False, mission_audit_s=1.0).start()
    run = ["--steps", "20", "--step-s", "0.05"]
    final_event = {"robot-ok": [], "robot-lost": ["--final-event-delay-s", "-1"],
                   "robot-late": ["--final-event-delay-s", "4"]}  # fmt: skip
    agents = {rid: AgentProcess(tmp, rid, s.zenoh_endpoint, [*run, *extra]).start() for rid, extra in
              final_event.items()}  # fmt: skip
    for rid in agents:
        wait_robot_online(s, rid)
    yield s, agents
    for a in agents.values():
        a.stop()
    s.stop()


def _mission(srv: ServerProcess, robot: str) -> dict:
    with srv.client() as op:
        r = op.post(f"/api/v1/robots/{robot}/missions", json={"target": "Mug"})
        assert r.status_code == 201, r.text
        return r.json()


def _get(srv: ServerProcess, mission_id: str) -> dict:
    with srv.client() as op:
        return op.get(f"/api/v1/missions/{mission_id}").json()


def _wait_status(srv: ServerProcess, mission_id: str, status: str, what: str) -> dict:
    return wait_for(lambda: (g := _get(srv, mission_id))["status"] == status and g, 20, what=what)


def test_a_lost_final_event_still_ends_the_mission_with_the_status_the_robot_reports(audited_server):
    srv, _ = audited_server
    m = _mission(srv, "robot-lost")
    done = _wait_status(srv, m["id"], "succeeded", "the end read from the state")
    assert done["result"].get("source") == SOURCE_ROBOT_STATE
    assert "finished" not in [e["event"] for e in done["events"]]
    with srv.client() as op:
        robot = op.get("/api/v1/robots/robot-lost").json()
        assert op.get("/api/v1/stats").json()["missions_ended_from_state"] >= 1
    assert robot["mission_id"] is None


def test_a_late_final_event_replaces_the_provisional_end(audited_server):
    srv, _ = audited_server
    m = _mission(srv, "robot-late")
    first = _wait_status(srv, m["id"], "succeeded", "the provisional end")
    assert first["result"].get("source") == SOURCE_ROBOT_STATE
    final = wait_for(
        lambda: (g := _get(srv, m["id"]))["result"].get("source") != SOURCE_ROBOT_STATE and g,
        20,
        what="event",
    )
    assert final["status"] == "succeeded" and final["result"]["detail"] == "target confirmed by the validator"
    assert final["events"][-1]["event"] == "finished"


def test_a_mission_whose_events_arrive_is_never_touched_by_the_audit(audited_server):
    srv, _ = audited_server
    for _ in range(2):
        m = _mission(srv, "robot-ok")
        done = _wait_status(srv, m["id"], "succeeded", "success")
        assert done["result"]["detail"] == "target confirmed by the validator"
        assert "source" not in done["result"]
