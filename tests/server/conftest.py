"""Fixtures: a real server process and robot processes on real Zenoh (free loopback ports)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from .harness import AgentProcess, ServerProcess


@pytest.fixture
def server(tmp_path) -> Iterator[ServerProcess]:
    s = ServerProcess(tmp_path).start()
    yield s
    if s.proc is not None and s.proc.poll() is None:
        s.stop()


@pytest.fixture
def agents(tmp_path, server) -> Iterator[callable]:
    started: list[AgentProcess] = []

    def start(robot: str = "robot-0", *extra: str, real: bool = False) -> AgentProcess:
        a = AgentProcess(tmp_path, robot, server.zenoh_endpoint, list(extra), real=real).start()
        started.append(a)
        return a

    yield start
    for a in started:
        a.stop()


@pytest.fixture(scope="module")
def fleet_server(tmp_path_factory) -> Iterator[tuple[ServerProcess, dict[str, AgentProcess]]]:
    """One server (1 s robot answer timeout) with three robots, shared by a module's tests:

    - ``robot-0``: runs scripted missions of 40 steps of 50 ms (about 2 s);
    - ``robot-slow``: never answers goals (the 504 path);
    - ``robot-gone``: came up once, then stopped (known and offline: the 503 path).
    """
    tmp = tmp_path_factory.mktemp("fleet")
    s = ServerProcess(tmp, request_timeout_s=1.0).start()
    agents = {
        "robot-0": AgentProcess(
            tmp, "robot-0", s.zenoh_endpoint, ["--steps", "40", "--step-s", "0.05"]
        ).start(),
        "robot-slow": AgentProcess(tmp, "robot-slow", s.zenoh_endpoint, ["--hang-goals"]).start(),
        "robot-gone": AgentProcess(tmp, "robot-gone", s.zenoh_endpoint).start(),
    }
    from .harness import wait_for, wait_robot_online

    for rid in agents:
        wait_robot_online(s, rid)
    agents["robot-gone"].stop()
    with s.client() as c:
        wait_for(
            lambda: not c.get("/api/v1/robots/robot-gone").json()["online"], 10, what="robot-gone offline"
        )
    yield s, agents
    for a in agents.values():
        a.stop()
    s.stop()
