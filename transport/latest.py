"""Latest-value history: a late subscriber gets each publisher's last sample of a ``latest`` topic (``state``).

Publisher side (``LatestSource``): the bus keeps the last frame it sent on the key, answers a queryable there
with it, and holds a liveliness token on the same key while it does. Liveliness tokens live apart from data,
so the token never reaches data subscribers; it only says "someone here holds this key's latest value".

Subscriber side (``LatestFetcher``): it watches those tokens, and for each key that has one it declares a
querier and asks it once the querier matches a queryable. Why not one ``get`` when subscribing: a peer learns
the other peers by gossip after its session opens, and each publisher's declarations reach it only once its
link to that publisher is up. A single early ``get`` finds no queryable and returns nothing at once (on a loaded
2-core machine this lost the state of 13 late joiners in 40). Token and queryable declarations can also arrive
in either order, hence the wait for the querier to match rather than a ``get`` on the token alone.

The fetcher gives Zenoh no Python callback: it polls channel handlers on its own thread, which ``undeclare``
joins. Python callbacks that Zenoh fires while a process exits (token withdrawals, matching changes, a query
ending) can run after the interpreter started finalising, and then abort the process ("FATAL: exception not
rethrown", 2 exits in 60 under load with callbacks here).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

import zenoh

log = logging.getLogger("transport.bus")

AcceptFn = Callable[[str, zenoh.ZBytes], None]
"""``accept(key, payload)``: queue a fetched sample for delivery, as if it had arrived live."""


class LatestSource:
    """The queryable and liveliness token that serve the last frame published on one key."""

    def __init__(self, session: Any, key: str, last_frame: Callable[[], bytes | None]) -> None:
        self.key = key
        ke = zenoh.KeyExpr(key)
        self._closing = False

        def on_query(query: zenoh.Query) -> None:
            with query:  # finalise the query even without a reply, or the querier waits for its timeout
                data = last_frame()
                if data is not None and not self._closing:
                    query.reply(ke, data)

        # The queryable first: a subscriber that sees the token before the queryable waits for the match.
        self._qbl = session.declare_queryable(key, on_query)
        self._token = session.liveliness().declare_token(key)

    def undeclare(self) -> None:
        self._closing = True
        for entity in (self._token, self._qbl):
            _undeclare(entity, f"latest source {self.key}")


class LatestFetcher:
    """Fetch the latest value of every key matching ``selectors`` whose publisher holds a token, once each.

    ``live_keys`` is the subscription's set of keys that already delivered a live sample: a stored value is
    older than any live one, so it is not delivered for those keys. ``accept`` runs on the fetcher's thread.
    """

    POLL_S = 0.05
    """Check period while a followed key waits for its queryable or for its first frame, seconds."""
    IDLE_S = 0.2
    """Check period for new tokens otherwise, seconds (a late joiner's state comes at most this much later)."""
    MAX_EMPTY = 40
    """Matched queries that came back empty before a key is given up (its publisher has not published yet:
    its first sample then arrives live)."""

    def __init__(
        self,
        session: Any,
        name: str,
        selectors: list[str],
        accept: AcceptFn,
        live_keys: set[str],
        timeout_s: float,
    ) -> None:
        self._session = session
        self._accept = accept
        self._live = live_keys
        self._timeout_s = timeout_s
        self._queriers: dict[str, Any] = {}
        """Keys with a token -> their querier (fetcher thread only)."""
        self._empty: dict[str, int] = {}
        self._done: set[str] = set()
        """Keys whose stored value was delivered (or given up); asked no more until their token goes."""
        self._stop = threading.Event()
        # Ends queries in flight on close, and waits until Zenoh has released them.
        self._cancel = zenoh.CancellationToken()
        self._subs = [session.liveliness().declare_subscriber(sel, history=True) for sel in selectors]
        self._thread = threading.Thread(target=self._run, name=f"drnav-latest:{name}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._read_tokens()
                waiting = self._ask_ready()
            except Exception as e:  # the session closed under us
                if self._stop.is_set():
                    return
                log.warning("latest-value fetch failed: %s", e)
                waiting = True
            self._stop.wait(self.POLL_S if waiting else self.IDLE_S)

    def _read_tokens(self) -> None:
        for sub in self._subs:
            while (sample := sub.try_recv()) is not None:
                key = str(sample.key_expr)
                if sample.kind == zenoh.SampleKind.PUT:
                    if key not in self._queriers:
                        self._queriers[key] = self._session.declare_querier(key, timeout=self._timeout_s)
                else:  # the publisher left: a new one on this key is asked again
                    querier = self._queriers.pop(key, None)
                    self._done.discard(key)
                    self._empty.pop(key, None)
                    self._live.discard(key)  # its stored value will be newer than what was delivered
                    if querier is not None:
                        _undeclare(querier, key)

    def _ask_ready(self) -> bool:
        """Ask every followed key whose querier matches; True if some key still waits."""
        waiting = False
        for key, querier in list(self._queriers.items()):
            if key in self._done or key in self._live or self._stop.is_set():
                continue
            if not querier.matching_status.matching:
                waiting = True
                continue
            if self._ask(querier):
                self._done.add(key)
            elif (n := self._empty.get(key, 0) + 1) >= self.MAX_EMPTY:
                self._done.add(key)
            else:
                self._empty[key] = n
                waiting = True
        return waiting

    def _ask(self, querier: Any) -> bool:
        """One query; delivers the first reply per key unless a live sample came first. True if one came."""
        got = False
        for reply in querier.get(cancellation_token=self._cancel):
            ok = reply.ok
            if ok is None or self._stop.is_set():
                continue
            got = True
            key = str(ok.key_expr)
            if key in self._done or key in self._live:
                continue
            self._done.add(key)
            self._accept(key, ok.payload)
        return got

    def undeclare(self) -> None:
        """Stop following and release everything; safe to call twice."""
        self._stop.set()
        self._cancel.cancel()
        if threading.current_thread() is not self._thread:
            self._thread.join(self._timeout_s + 1.0)
            if self._thread.is_alive():
                log.warning("%s still running after %.1f s; leaving it", self._thread.name, self._timeout_s)
        for sub in self._subs:
            _undeclare(sub, "latest token subscriber")
        self._subs = []
        queriers, self._queriers = list(self._queriers.items()), {}
        for key, querier in queriers:
            _undeclare(querier, key)


def _undeclare(entity: Any, what: str) -> None:
    try:
        entity.undeclare()
    except Exception as e:  # already undeclared, or the session closed first
        log.debug("undeclare of %s failed: %s", what, e)
