"""A small LRU cache keyed on cost-map version, guarded against reused version numbers.

An entry is reused only when the version matches and the cost array is the same object or equal byte for
byte (a memcmp, ~0.05 ms for 500 x 500), so two different maps that happen to share a version number never
share an entry."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

import numpy as np

from agent.planning.costmap import Costmap

V = TypeVar("V")


class VersionCache(Generic[V]):
    """LRU of values computed from a cost map (and an optional extra key such as the goal)."""

    def __init__(self, maxsize: int = 4) -> None:
        if maxsize < 1:
            raise ValueError(f"cache maxsize must be >= 1, got {maxsize}")
        self.maxsize = maxsize
        self._d: OrderedDict[Hashable, tuple[np.ndarray, V]] = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get_or_build(self, costmap: Costmap, extra: Hashable, build: Callable[[], V]) -> tuple[V, bool]:
        """Return ``(value, built)``; ``built`` is True when ``build()`` ran (a cold query)."""
        key = (costmap.version, costmap.shape, costmap.res_m, costmap.origin_xy_m, extra)
        hit = self._d.get(key)
        if hit is not None and (hit[0] is costmap.cost or np.array_equal(hit[0], costmap.cost)):
            self._d.move_to_end(key)
            self.hits += 1
            return hit[1], False
        self.misses += 1
        value = build()
        self._d[key] = (costmap.cost, value)
        self._d.move_to_end(key)
        while len(self._d) > self.maxsize:
            self._d.popitem(last=False)
        return value, True

    def lookup(self, costmap: Costmap, extra: Hashable) -> tuple[bool, V | None]:
        """``(True, value)`` for a valid entry, else ``(False, None)`` (counted as a miss: the caller builds
        the value and :meth:`put` s it)."""
        key = (costmap.version, costmap.shape, costmap.res_m, costmap.origin_xy_m, extra)
        hit = self._d.get(key)
        if hit is not None and (hit[0] is costmap.cost or np.array_equal(hit[0], costmap.cost)):
            self._d.move_to_end(key)
            self.hits += 1
            return True, hit[1]
        self.misses += 1
        return False, None

    def put(self, costmap: Costmap, extra: Hashable, value: V) -> None:
        """Store (or replace) the value for this cost map and extra key."""
        key = (costmap.version, costmap.shape, costmap.res_m, costmap.origin_xy_m, extra)
        self._d[key] = (costmap.cost, value)
        self._d.move_to_end(key)
        while len(self._d) > self.maxsize:
            self._d.popitem(last=False)

    def clear(self) -> None:
        self._d.clear()

    def __len__(self) -> int:
        return len(self._d)
