"""Shared test fixtures. Everything binds to 127.0.0.1 only."""

from __future__ import annotations

import socket

import pytest


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (bound to port 0, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def tcp_port() -> int:
    return free_tcp_port()
