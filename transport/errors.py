"""Errors raised by the bus. The tree, drawn once::

    BusError                  anything the bus refuses or cannot do
    ├── BusOpenError          the Zenoh session could not open (port in use, bad endpoint); also a ValueError
    ├── BusClosedError        the bus was closed
    ├── NoResponderError      a request found nobody serving that key (fails at once)
    ├── BusTimeoutError       a responder exists but no reply came within the timeout
    └── RemoteError           the responder answered with an error (bad request, handler failure)

Bad arguments (an invalid robot id, a message of the wrong type) raise ``ValueError`` / ``TypeError``.
Bad payloads received from the network never raise: they are dropped, logged and counted in ``BusStats``.
"""

from __future__ import annotations


class BusError(Exception):
    """Base of every bus error."""


class BusOpenError(BusError, ValueError):
    """The Zenoh session could not be opened: an endpoint is in use or unresolvable, or the config is bad.

    Also a ``ValueError``, because it usually comes from what the user configured.
    """


class BusClosedError(BusError):
    """The bus was closed; nothing more can be requested through it."""


class NoResponderError(BusError):
    """Nobody serves the requested key (for example the robot is offline)."""

    def __init__(self, key: str) -> None:
        super().__init__(f"no responder for {key!r}: nobody serves this key (is the robot online?)")
        self.key = key


class BusTimeoutError(BusError):
    """A responder exists, but no reply arrived within the timeout."""

    def __init__(self, key: str, timeout_s: float) -> None:
        super().__init__(f"no reply from {key!r} within {timeout_s:g} s")
        self.key = key
        self.timeout_s = timeout_s


class RemoteError(BusError):
    """The responder replied with an error."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key!r} replied with an error: {message}")
        self.key = key
        self.message = message
