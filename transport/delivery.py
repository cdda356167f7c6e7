"""Delivery machinery of the bus: a bounded worker queue per subscription, and the handles users close."""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from transport.bus import Bus

log = logging.getLogger(__name__)

_clock = time.perf_counter


class BusHandle:
    """A declared subscription, queryable, token or watcher. ``close()`` is idempotent."""

    def __init__(self, key_expr: str, undeclare: list[Any], worker: Worker | None = None) -> None:
        self.key_expr = key_expr
        self._undeclare = undeclare
        self._worker = worker
        self._closed = False
        self._bus: Bus | None = None

    def close(self) -> None:
        """Stop receiving; nothing is delivered after this returns (except a callback already running)."""
        if self._closed:
            return
        self._closed = True
        if self._worker is not None:
            self._worker.closing = True
        if in_inline_delivery():  # on a Zenoh link thread: undeclaring from here could wait on itself
            threading.Thread(target=self._release, name=f"drnav-close:{self.key_expr}", daemon=True).start()
            return
        self._release()

    def _release(self) -> None:
        for entity in self._undeclare:
            try:
                entity.undeclare()
            except Exception as e:  # already undeclared or session closed: nothing left to release
                log.debug("undeclare of %s failed: %s", self.key_expr, e)
        if self._worker is not None:
            self._worker.stop(self._bus.config.close_timeout_s if self._bus else 2.0)
        if self._bus is not None:
            self._bus._forget(self)

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> BusHandle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_current = threading.local()
"""``_current.worker``: the Worker whose callback this thread is running (inline or on its thread), or None."""


def current_worker() -> Worker | None:
    """The Worker whose callback is running on this thread, if any."""
    return getattr(_current, "worker", None)


def in_inline_delivery() -> bool:
    """True on a Zenoh thread that is running a subscription callback inline (see ``Worker``)."""
    w = current_worker()
    return w is not None and threading.current_thread() is not w._thread


class Worker:
    """A bounded queue and one thread that hands its items to ``handle``, in order, one at a time.

    Inline fast path: when the queue is empty and no delivery is in progress, ``push`` runs ``handle`` at once
    on the calling (Zenoh) thread instead of waking the worker thread, which saves the thread hand-off (about
    15-20 µs a message on a loaded 2-core machine). Only callbacks that have proved fast get this: the first
    ``PROBATION`` deliveries, and every delivery after one that took longer than ``INLINE_MAX_S``, go through
    the thread until ``PROBATION`` fast ones in a row have passed; a callback that ever makes a blocking bus
    request (which would wait on the very link thread it runs on) never runs inline again. Order, the bound
    with drop-oldest and lossless items are unchanged: whenever anything is queued or being delivered, items
    queue as before.
    """

    INLINE_MAX_S = 0.0005
    """A delivery slower than this sends the subscription back to its thread."""
    PROBATION = 16
    """Fast deliveries in a row, on the thread, before a subscription may be delivered inline."""

    def __init__(
        self,
        name: str,
        queue_size: int,
        handle: Callable[[Any], None],
        on_drop: Callable[[Any], None],
        inline: bool = True,
    ):
        self._items: deque[tuple[Any, bool]] = deque()
        self._droppable = 0
        # ``with self._lock`` rather than ``with self._cond``: Condition.__enter__ is a Python-level call,
        # about 70 ns more per use, twice per message.
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._queue_size = max(1, queue_size)
        self._handle = handle
        self._on_drop = on_drop
        self._busy = False
        """A delivery is running (inline or on the thread); at most one at a time."""
        self._inline_allowed = inline
        self._fast = 0
        """Fast deliveries in a row; inline once it reaches PROBATION."""
        self._inline_ok = False
        """``_inline_allowed and _fast >= PROBATION``, kept up to date so ``push`` tests one flag."""
        self.closing = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def never_inline(self) -> None:
        """Deliver on the thread from now on (the callback blocks on the bus)."""
        self._inline_allowed = False
        self._inline_ok = False

    def push(self, item: Any, droppable: bool) -> None:
        """Queue an item. Droppable items are bounded (the oldest goes); lossless ones are never dropped."""
        dropped = None
        with self._lock:
            if self.closing:
                return
            if self._inline_ok and not self._busy and not self._items:
                self._busy = True
            else:
                if droppable and self._droppable >= self._queue_size:
                    for i, (old, old_droppable) in enumerate(self._items):
                        if old_droppable:
                            dropped = old
                            del self._items[i]
                            self._droppable -= 1
                            break
                self._items.append((item, droppable))
                self._droppable += droppable
                self._cond.notify_all()
                item = None
        if dropped is not None:
            self._on_drop(dropped)
        if item is not None:
            self._deliver(item)

    def _deliver(self, item: Any) -> None:
        """Run ``handle`` for one item (``_busy`` is set), then account for how long it took."""
        outer = getattr(_current, "worker", None)
        _current.worker = self
        t0 = _clock()
        try:
            self._handle(item)
        finally:
            dt = _clock() - t0
            _current.worker = outer
            with self._lock:
                self._busy = False
                self._fast = fast = self._fast + 1 if dt <= self.INLINE_MAX_S else 0
                self._inline_ok = self._inline_allowed and fast >= self.PROBATION
                if self._items or self.closing:  # the thread has work waiting for us, or stop() waits
                    self._cond.notify_all()  # (never otherwise: it would wake the idle thread every message)

    def _run(self) -> None:
        while True:
            with self._lock:
                while (not self._items or self._busy) and not self.closing:
                    self._cond.wait(timeout=0.5)
                if self.closing:
                    return
                item, droppable = self._items.popleft()
                self._droppable -= droppable
                self._busy = True
            try:
                self._deliver(item)
            except Exception:  # handle() catches callback errors itself; this is a bus bug: keep delivering
                log.exception("%s: delivery failed", self._thread.name)

    def stop(self, timeout_s: float) -> None:
        """Drop what is queued and stop; waits up to ``timeout_s`` for a callback already running."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            self.closing = True
            self._items.clear()
            self._droppable = 0
            self._cond.notify_all()
            if current_worker() is not self:  # an inline callback elsewhere: let it finish
                while self._busy and (left := deadline - time.monotonic()) > 0:
                    self._cond.wait(left)
        if threading.current_thread() is not self._thread:
            self._thread.join(max(0.0, deadline - time.monotonic()))
            if self._thread.is_alive() or (self._busy and current_worker() is not self):
                log.warning(
                    "%s still running a callback after %.1f s; leaving it", self._thread.name, timeout_s
                )
