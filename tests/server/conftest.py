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
