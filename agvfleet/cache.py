"""A bounded cache with first-in first-out eviction, its entries optionally tied to a version.

The planner keeps searches (legs, base routes, base trees toward targets, potentials) in
these: each is bounded, the oldest *inserted* entry goes first (overwriting an entry keeps
its place), and an entry stored under a version (an AGV's belief version,
:meth:`agvfleet.costs.CostModel.belief_version`) reads as missing under any other.

>>> cache = FifoCache(2)
>>> cache.put("a", 1, version=0); cache.put("b", 2); cache.put("c", 3)
>>> "a" in cache, cache.get("b"), cache.get("c", version=1), len(cache)
(False, 2, None, 2)
"""

from __future__ import annotations

from typing import Any, Hashable

__all__ = ["FifoCache"]


class FifoCache:
    """At most ``capacity`` entries, evicted oldest-inserted first; ``get`` counts ``hits`` and ``misses``.

    Values must not be None (None is what a miss reads). ``capacity`` may be lowered at any
    time (the next ``put`` evicts down to it); 0 keeps nothing.
    """

    __slots__ = ("capacity", "_data", "hits", "misses")

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._data: dict[Hashable, tuple[Any, Any]] = {}
        self.hits = 0
        self.misses = 0

    def get(self, key: Hashable, version: Any = None) -> Any:
        """The value under ``key`` if it was stored with ``version``, else None."""
        hit = self._data.get(key)
        if hit is not None and hit[0] == version:
            self.hits += 1
            return hit[1]
        self.misses += 1
        return None

    def put(self, key: Hashable, value: Any, version: Any = None) -> None:
        """Store ``value`` under ``key`` and ``version``; a new key first evicts the oldest while full."""
        data = self._data
        if key not in data:
            while data and len(data) >= self.capacity:
                data.pop(next(iter(data)))
            if self.capacity <= 0:
                return
        data[key] = (version, value)

    @property
    def full(self) -> bool:
        """True when a new key would evict an entry."""
        return len(self._data) >= self.capacity

    def __contains__(self, key: Hashable) -> bool:
        return key in self._data

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"FifoCache({len(self._data)}/{self.capacity}, hits={self.hits}, misses={self.misses})"
