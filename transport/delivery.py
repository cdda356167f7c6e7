"""Delivery machinery of the bus: a bounded worker queue per subscription, and the handles users close."""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from transport.bus import Bus

log = logging.getLogger(__name__)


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


class Worker:
    """A bounded queue and one thread that hands its items to ``handle``, in order."""

    def __init__(
        self, name: str, queue_size: int, handle: Callable[[Any], None], on_drop: Callable[[Any], None]
    ):
        self._items: deque[tuple[Any, bool]] = deque()
        self._droppable = 0
        self._cond = threading.Condition()
        self._queue_size = max(1, queue_size)
        self._handle = handle
        self._on_drop = on_drop
        self.closing = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def push(self, item: Any, droppable: bool) -> None:
        """Queue an item. Droppable items are bounded (the oldest goes); lossless ones are never dropped."""
        dropped = None
        with self._cond:
            if self.closing:
                return
            if droppable and self._droppable >= self._queue_size:
                for i, (old, old_droppable) in enumerate(self._items):
                    if old_droppable:
                        dropped = old
                        del self._items[i]
                        self._droppable -= 1
                        break
            self._items.append((item, droppable))
            self._droppable += droppable
            self._cond.notify()
        if dropped is not None:
            self._on_drop(dropped)

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._items and not self.closing:
                    self._cond.wait(timeout=0.5)
                if self.closing:
                    return
                item, droppable = self._items.popleft()
                self._droppable -= droppable
            self._handle(item)

    def stop(self, timeout_s: float) -> None:
        with self._cond:
            self.closing = True
            self._items.clear()
            self._droppable = 0
            self._cond.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                log.warning(
                    "%s still running a callback after %.1f s; leaving it", self._thread.name, timeout_s
                )
