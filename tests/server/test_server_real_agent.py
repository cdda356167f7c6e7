"""The server against the real ``drnav agent --sim`` over real Zenoh: goal, live telemetry, cancel, e-stop."""

from __future__ import annotations

import pytest

from .harness import REPO, wait_for, wait_mission_status, wait_robot_online

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        not (REPO / "agent" / "control" / "cli.py").exists(),
        reason="drnav agent (agent/control/cli.py) has not landed",
    ),
]


def test_real_agent_goal_telemetry_cancel_and_estop(server, agents):
    # 10 steps/s: a mission lasts long enough to be busy, canceled and e-stopped mid-way.
    agents("sim-0", "--sim", "--seed", "3", "--rate", "10", "--log-level", "WARNING", real=True)
    robot = wait_robot_online(server, "sim-0", timeout_s=60)
    assert robot["estop"] is False
    with server.client() as c:
        r = c.post("/api/v1/robots/sim-0/missions", json={"target": "Mug"})
        assert r.status_code == 201, r.text
        m = r.json()
        # The real agent reports progress: events in the store, its pose moving, its step counting up.
        wait_mission_status(c, m["id"], {"exploring", "verifying", "succeeded", "failed"}, timeout_s=30)
        wait_for(lambda: (c.get("/api/v1/robots/sim-0").json()["step"] or 0) > 3, 30, what="agent steps")
        busy = c.post("/api/v1/robots/sim-0/missions", json={"target": "Laptop"})
        assert busy.status_code == 409, busy.text
        canceled = c.post(f"/api/v1/missions/{m['id']}/cancel")
        assert canceled.status_code == 200 and canceled.json()["status"] == "canceled"
        # The agent's own events tell the same story, ending in canceled.
        wait_for(lambda: c.get(f"/api/v1/missions/{m['id']}").json()["events"][-1]["status"] == "canceled", 10,
                 what="the agent's canceled event")  # fmt: skip
        events = c.get(f"/api/v1/missions/{m['id']}").json()["events"]
        assert events[0]["status"] in {"accepted", "exploring"} and len(events) >= 3
        wait_for(lambda: c.get("/api/v1/robots/sim-0").json()["mission_id"] is None, 20, what="agent idle")
        # E-stop: engaged, goals refused with the agent's own reason, released, goals accepted again.
        assert c.post("/api/v1/robots/sim-0/estop").json() == {"estop": True}
        refused = c.post("/api/v1/robots/sim-0/missions", json={"target": "Mug"})
        assert refused.status_code == 409, refused.text
        assert c.delete("/api/v1/robots/sim-0/estop").json() == {"estop": False}
        again = c.post("/api/v1/robots/sim-0/missions", json={"target": "Mug"})
        assert again.status_code == 201, again.text
        c.post(f"/api/v1/missions/{again.json()['id']}/cancel")
