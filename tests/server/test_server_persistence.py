"""The store survives a SIGKILLed server: history intact, duplicates ignored, the running mission tracked again."""

from __future__ import annotations

import sqlite3

from server.store import Store
from transport.messages import MissionEvent

from .harness import AgentProcess, ServerProcess, wait_for, wait_mission_status, wait_robot_online


def test_sigkill_mid_mission_then_restart_keeps_history_and_tracks_the_mission(tmp_path):
    srv = ServerProcess(tmp_path, viser=False).start()
    agent = AgentProcess(
        tmp_path, "robot-0", srv.zenoh_endpoint, ["--steps", "120", "--step-s", "0.05"]
    ).start()
    try:
        wait_robot_online(srv, "robot-0")
        with srv.client() as op:
            m = op.post("/api/v1/robots/robot-0/missions", json={"target": "Mug"}).json()
            wait_for(
                lambda: len(op.get(f"/api/v1/missions/{m['id']}").json()["events"]) >= 3, 10, what="3 events"
            )
            before = op.get(f"/api/v1/missions/{m['id']}").json()
        assert before["status"] in {"exploring", "verifying"}
        srv.kill()  # SIGKILL: no shutdown code runs
        # The file is a consistent WAL database with the events written so far.
        with sqlite3.connect(srv.db) as db:
            assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
            n = db.execute("SELECT COUNT(*) FROM events WHERE mission_id = ?", (m["id"],)).fetchone()[0]
        assert n >= len(before["events"])

        srv2 = ServerProcess(
            tmp_path, port=srv.port, zenoh_port=srv.zenoh_port, db=srv.db, viser=False
        ).start()
        srv.proc = srv2.proc
        with srv2.client() as op:
            after = op.get(f"/api/v1/missions/{m['id']}").json()
            assert after["target"] == "Mug" and after["created_ns"] == before["created_ns"]
            got = [(e["seq"], e["event"]) for e in after["events"]]
            assert got[: len(before["events"])] == [(e["seq"], e["event"]) for e in before["events"]]
            # Tracked again: the robot's further events (and its end) arrive, none duplicated.
            done = wait_mission_status(op, m["id"], {"succeeded"}, timeout_s=30)
            seqs = [e["seq"] for e in done["events"]]
            assert len(seqs) == len(set(seqs)) and done["events"][-1]["event"] == "finished"
            assert op.get("/api/v1/robots/robot-0").json()["online"] is True
    finally:
        agent.stop()
        srv.stop()


def test_robot_lost_mid_mission_interrupts_it(tmp_path):
    srv = ServerProcess(tmp_path, viser=False).start()
    agent = AgentProcess(
        tmp_path, "robot-0", srv.zenoh_endpoint, ["--steps", "200", "--step-s", "0.05"]
    ).start()
    try:
        wait_robot_online(srv, "robot-0")
        with srv.client() as op:
            m = op.post("/api/v1/robots/robot-0/missions", json={"target": "Mug"}).json()
            wait_mission_status(op, m["id"], {"exploring"})
            agent.kill()
            lost = wait_mission_status(op, m["id"], {"interrupted"}, timeout_s=10)
            assert "robot lost" in lost["result"]["detail"]
            assert op.get("/api/v1/robots/robot-0").json()["online"] is False
            assert op.post("/api/v1/robots/robot-0/missions", json={"target": "Mug"}).status_code == 503
    finally:
        srv.stop()


def _event(seq: int, status: str = "exploring", mission: str = "m-1") -> MissionEvent:
    return MissionEvent(
        seq=seq, robot_id="r", mission_id=mission, event=f"e{seq}", status=status, target="Mug"
    )


def test_each_event_is_written_once_and_terminal_status_is_final(tmp_path):
    store = Store(tmp_path / "s.db")
    try:
        assert store.journal_mode() == "wal"
        assert store.add_event("r", _event(1))[0] is True
        assert store.add_event("r", _event(1))[0] is False  # redelivered (late-joiner cache): ignored
        store.add_event("r", _event(3, "succeeded"))
        store.add_event("r", _event(2, "verifying"))  # late, older than the terminal one
        m = store.get_mission("m-1")
        assert m["status"] == "succeeded" and m["target"] == "Mug"
        assert [e["seq"] for e in store.events("m-1")] == [1, 2, 3]
        # A restarted agent numbering from 1 again is not mistaken for duplicates in its new mission.
        assert store.add_event("r", _event(1, mission="m-2"))[0] is True
    finally:
        store.close()
    again = Store(tmp_path / "s.db")
    try:
        assert [e["seq"] for e in again.events("m-1")] == [1, 2, 3]
    finally:
        again.close()
