"""Latest-value history: a late subscriber gets each publisher's last sample of a ``latest`` topic (``state``).

Publisher side (``LatestSource``): the bus keeps the last frame it sent on the key, answers a queryable there
with it, and holds a liveliness token on the same key while it does. Liveliness tokens live apart from data,
so the token never reaches data subscribers; it only says "someone here holds this key's latest value".

Subscriber side (``LatestFetcher``): it watches those tokens, and for each key that has one it declares a
querier and asks it once the querier matches a queryable. Why not one ``get`` when subscribing: a peer learns
the other peers by gossip after its session opens, and each publisher's declarations reach it only once its
link to that publisher is up. A single early ``get`` finds no queryable and returns nothing at once (on a loaded
2-core machine this lost the state of 13 late joiners in 40). Token and queryable declarations can also arrive
in either order, hence the querier's matching listener rather than a ``get`` on the token alone.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

import zenoh

from transport.delivery import Worker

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
            try:
                entity.undeclare()
            except Exception as e:  # already undeclared, or the session closed first
                log.debug("undeclare of latest source %s failed: %s", self.key, e)


class _Key:
    """One publisher key the fetcher follows: its querier and the querier's matching listener."""

    def __init__(self, querier: Any, listener: Any) -> None:
        self.querier = querier
        self.listener = listener

    def undeclare(self) -> None:
        for entity in (self.listener, self.querier):
            try:
                entity.undeclare()
            except Exception as e:
                log.debug("undeclare of latest querier failed: %s", e)


class LatestFetcher:
    """Fetch the latest value of every key matching ``selectors`` whose publisher holds a token, once each.

    ``live_keys`` is the subscription's set of keys that already delivered a live sample: a stored value is
    older than any live one, so it is not delivered for those keys. Declarations and queries run on the
    fetcher's own thread, never on a Zenoh callback thread.
    """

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
        self._lock = threading.Lock()
        self._keys: dict[str, _Key] = {}
        self._done: set[str] = set()
        """Keys whose stored value was delivered (or superseded by a live sample); asked no more."""
        self._closing = False
        self.fetched = 0
        """Stored values delivered."""
        # Unbounded and lossless: items are token and matching changes, a handful per publisher.
        self._worker = Worker(f"drnav-latest:{name}", 1 << 30, self._handle, lambda _i: None, inline=False)
        self._subs: list[Any] = []
        for selector in selectors:
            self._subs.append(session.liveliness().declare_subscriber(selector, self._on_token, history=True))

    # Zenoh callback threads: only queue.
    def _on_token(self, sample: zenoh.Sample) -> None:
        self._worker.push(("token", str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT), False)

    def _handle(self, item: tuple[str, str, bool]) -> None:
        what, key, up = item
        if self._closing:
            return
        if what == "token" and up:
            self._follow(key)
        elif what == "token":
            self._forget(key)
        elif up:  # the key's querier now matches a queryable
            self._ask(key)

    def _follow(self, key: str) -> None:
        with self._lock:
            if key in self._keys:
                return
        querier = self._session.declare_querier(key, timeout=self._timeout_s)
        listener = querier.declare_matching_listener(
            lambda status: self._worker.push(("match", key, bool(status.matching)), False)
        )
        with self._lock:
            self._keys[key] = _Key(querier, listener)
        # The listener reports changes only; the queryable may already be known.
        if querier.matching_status.matching:
            self._ask(key)

    def _forget(self, key: str) -> None:
        """The publisher left: a new one on this key is asked again, and its stored value counts as new."""
        with self._lock:
            entry = self._keys.pop(key, None)
            self._done.discard(key)
            self._live.discard(key)
        if entry is not None:
            entry.undeclare()

    def _ask(self, key: str) -> None:
        with self._lock:
            entry = self._keys.get(key)
            if entry is None or key in self._done or key in self._live:
                return

        def on_reply(reply: zenoh.Reply) -> None:
            ok = reply.ok
            if ok is None or self._closing:
                return
            rkey = str(ok.key_expr)
            with self._lock:
                if rkey in self._done or rkey in self._live:  # asked twice, or a live sample came first
                    return
                self._done.add(rkey)
                self.fetched += 1
            self._accept(rkey, ok.payload)

        try:
            entry.querier.get(on_reply)
        except Exception as e:  # the session is closing
            log.debug("latest query on %s failed: %s", key, e)

    def undeclare(self) -> None:
        """Stop following; safe to call twice."""
        self._closing = True
        for sub in self._subs:
            try:
                sub.undeclare()
            except Exception as e:
                log.debug("undeclare of latest token subscriber failed: %s", e)
        self._worker.stop(self._timeout_s)
        with self._lock:
            entries, self._keys = list(self._keys.values()), {}
        for entry in entries:
            entry.undeclare()
