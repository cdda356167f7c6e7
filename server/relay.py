"""Reaching viser through the server's own port, behind the server's auth.

viser runs its own HTTP + WebSocket server on 127.0.0.1 with an ephemeral port and has no auth of its own and
accepts any origin. The server relays ``/viser/*`` assets and the ``/viser`` WebSocket to it after checking the
caller's token, per connection:

- The relay opens its upstream WebSocket with a one-time nonce in the query string, registered with the caller's
  role. ``role_for_client`` maps a viser client back to that role, so the GUI panel it gets matches (operators get
  commands, viewers a read-only panel).
- For a viewer connection the relay itself forwards only camera messages upstream; GUI updates and clicks are
  dropped and counted. So even a hand-crafted client with a viewer token cannot press a GUI button.
"""

from __future__ import annotations

import logging
import secrets
import threading
from collections import Counter
from typing import Any
from urllib.parse import parse_qs, urlsplit

import msgspec

from .auth import Role

log = logging.getLogger(__name__)

VIEWER_ALLOWED_MESSAGES = frozenset({"ViewerCameraMessage"})
"""Client-to-server viser message types a viewer connection may send (everything else is a command path)."""


def viser_subprotocol(offered: list[str]) -> str | None:
    """The ``viser-v<version>`` subprotocol among those a browser offered, if any."""
    return next((p for p in offered if p.startswith("viser-v")), None)


class ViserRoles:
    """Nonce -> role for relayed connections, and viser client id -> role lookups. Thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._by_nonce: dict[str, Role] = {}
        self.dropped: Counter[str] = Counter()

    def issue(self, role: Role) -> str:
        nonce = secrets.token_urlsafe(18)
        with self._lock:
            self._by_nonce[nonce] = role
        return nonce

    def release(self, nonce: str) -> None:
        with self._lock:
            self._by_nonce.pop(nonce, None)

    def role_for_nonce(self, nonce: str) -> Role:
        with self._lock:
            return self._by_nonce.get(nonce, Role.VIEWER)

    def role_for_client(self, server: Any, client_id: int) -> Role:
        """The role of a connected viser client; VIEWER unless it came through the relay as an operator.

        viser keeps no public record of a client's request URL, so this reads its websocket server's live
        connection table; if that ever changes, every client falls back to the read-only panel (safe).
        """
        try:
            conn = server._websock_server._live_connections[client_id]
            query = urlsplit(conn.request.path).query
            nonce = parse_qs(query).get("drnav", [""])[0]
        except (AttributeError, KeyError, TypeError):
            return Role.VIEWER
        return self.role_for_nonce(nonce)

    def allow_upstream(self, role: Role, raw: bytes) -> bool:
        """Whether a client-to-viser frame may pass for a connection of ``role``."""
        if role is Role.OPERATOR:
            return True
        try:
            kind = msgspec.msgpack.decode(raw).get("type", "?")
        except (msgspec.DecodeError, AttributeError):
            kind = "undecodable"
        if kind in VIEWER_ALLOWED_MESSAGES:
            return True
        self.dropped[str(kind)] += 1
        return False
