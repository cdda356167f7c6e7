"""Shutting an agent down ends every mission it accepted, including one its control thread had not started."""

from __future__ import annotations

import pytest

from agent.control.agent_node import AgentNode, AgentOptions
from agent.control.sim_source import SimSource
from tests.control._events import EventLog
from tests.transport._helpers import bus_pair, wait_matched, wait_until
from transport import keys, messages

RID = "agent-s"


@pytest.mark.parametrize("started", [False, True], ids=["never-started", "running"])
def test_close_right_after_a_goal_ends_that_mission_as_interrupted(tcp_port: int, started: bool) -> None:
    with bus_pair(tcp_port) as (server, agent_bus):
        log = EventLog(server, RID)
        node = AgentNode(agent_bus, SimSource(3), AgentOptions(robot_id=RID, rate_hz=0.0))
        if started:
            node.start()
            wait_matched(server, keys.query_key(RID, "goal"), "queryable")
        reply = node.on_goal(messages.MissionRequest(mission_id="m-s", target="mug"))
        assert reply.accepted
        # Closing at once: when started, the control thread may or may not have taken the mission yet.
        node.close()

        def statuses() -> list[str]:
            return log.statuses("m-s")

        assert wait_until(lambda: statuses()[-1:] == ["interrupted"], 10.0), statuses()
        assert statuses().count("interrupted") == 1
        if not started:
            assert statuses() == ["interrupted"]  # it never began: no accepted/exploring events
            last = log.all()[-1]
            assert last.target == "Mug" and "before the mission started" in last.detail
