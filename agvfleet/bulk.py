"""Building and reading large graphs fast (floors of 100,000 arcs and more).

Example
-------
>>> import networkx as nx
>>> g = nx.DiGraph([("a", "b", {"length": 1.0})])
>>> arcs_of(g)
[('a', 'b', {'length': 1.0})]
"""

from __future__ import annotations

import contextlib
import functools
import gc
from typing import Any, Callable, Iterator, TypeVar

import networkx as nx

__all__ = ["gc_paused", "collections_rare", "arcs_of", "FULL_COLLECTION_EVERY", "YOUNG_COLLECTION_AFTER"]

_F = TypeVar("_F", bound=Callable[..., Any])


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()


def gc_paused(func: _F) -> _F:
    """Run ``func`` with Python's cyclic garbage collector paused (switched back on after,
    if it was on). Building a floor of 100,000 arcs allocates millions of objects and no
    garbage cycles; with the collector on, its full passes over the growing heap take a
    third of the time. Nothing is leaked: garbage made meanwhile is collected afterwards.

    >>> @gc_paused
    ... def build():
    ...     return gc.isenabled()
    >>> build(), gc.isenabled()
    (False, True)
    """
    @functools.wraps(func)
    def paused(*args: Any, **kwargs: Any) -> Any:
        with _collector_paused():
            return func(*args, **kwargs)

    return paused  # type: ignore[return-value]


#: While a run goes, a full collection at most every this many middle-generation ones (Python's
#: default is 10): a run's heap grows by long-lived objects (an estimator per AGV and arc, the
#: record rows) and its full passes find next to no garbage -- 1,000 AGVs on the warehouse for
#: 600 s: 8 full passes took 2.3 s of 21.8 s and freed 93 objects.
FULL_COLLECTION_EVERY = 100

#: While a run goes, a young-generation collection after this many more allocations than
#: deallocations of tracked objects (Python's default is 700). Most of a run's objects (reports,
#: events, search state) die young by reference counting; a young pass traverses the rest, which
#: at 700 it does every few arcs driven. 1,000 AGVs on the warehouse for 300 s: the collector's
#: time fell from about 2.0 s to 1.0 s, the peak memory stayed at 599 MB.
YOUNG_COLLECTION_AFTER = 10_000


@contextlib.contextmanager
def collections_rare(young: int = YOUNG_COLLECTION_AFTER, every: int = FULL_COLLECTION_EVERY) -> Iterator[None]:
    """Run the body with Python's young-generation collections after ``young`` net allocations
    at least, and full (oldest-generation) ones ``every`` middle-generation collections at most;
    short-lived garbage cycles (finished simpy processes) still go within ``young`` allocations.
    The thresholds are restored after.

    >>> before = gc.get_threshold()
    >>> with collections_rare(5000, 50):
    ...     gc.get_threshold()[0] >= 5000, gc.get_threshold()[2]
    (True, 50)
    >>> gc.get_threshold() == before
    True

    Automatic collection switched off (a threshold of 0) stays off.
    """
    first, middle, full = gc.get_threshold()
    gc.set_threshold(max(first, young) if first else 0, middle, max(full, every))  # (0: kept off)
    try:
        yield
    finally:
        now = gc.get_threshold()
        gc.set_threshold(first, now[1], full)


def arcs_of(g: nx.DiGraph) -> list[tuple[Any, Any, dict]]:
    """``list(g.edges(data=True))``, in the same order, built from the adjacency (a tenth of
    the time on a floor of 100,000 arcs).

    >>> g = nx.DiGraph([(1, 2), (2, 1), (1, 3)])
    >>> arcs_of(g) == list(g.edges(data=True))
    True
    """
    return [(u, v, d) for u, nbrs in g.adjacency() for v, d in nbrs.items()]
