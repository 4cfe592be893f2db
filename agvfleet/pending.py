"""The coordinator's queue of pending tasks: released, not yet given to an AGV, oldest first.

Dispatch walks it oldest first and stops at the first task that finds no idle AGV; under port
caps (:class:`agvfleet.dispatch.PortGate`) it looks only at tasks whose pickup may take one
more AGV. At warehouse scale the queue holds thousands of tasks while a handful of ports are
open, so the queue counts its tasks per pickup: a walk ends once it has passed every task at
an open port, and a task given away is found by bisection, not by a pass over the queue.

Example
-------
>>> from agvfleet.domain import Task
>>> queue = PendingTasks()
>>> for k in (3, 1, 2):
...     queue.add(Task(f"G{k}", "P1" if k < 3 else "P2", "P9", release_s=float(k)))
>>> [t.task_id for t in queue], queue.at_pickup["P1"]
(['G1', 'G2', 'G3'], 2)
>>> queue.take_out({queue[0]})
>>> [t.task_id for t in queue], queue.at_pickup["P1"]
(['G2', 'G3'], 1)
"""

from __future__ import annotations

import bisect
from collections import Counter
from typing import Any, Iterable

from agvfleet.domain import Task

__all__ = ["PendingTasks", "release_order"]

#: :meth:`PendingTasks.take_out` bisects for at most this many tasks, else filters in one pass.
FEW_GONE = 8


def release_order(task: Task) -> tuple[float, str]:
    """The queue's order: by release time (s), then task id."""
    return task.release_s, task.task_id


class PendingTasks(list):
    """The pending tasks in :func:`release_order`: a list to read, changed only through
    :meth:`add`, :meth:`withdraw` and :meth:`take_out`, which keep the counts (the list's own
    ways to change it raise ``TypeError``).

    Attributes
    ----------
    at_pickup : Counter
        pickup node -> how many of the tasks wait there.
    pinned : int
        How many of them are pinned to an AGV.
    """

    def __init__(self) -> None:
        super().__init__()
        self.at_pickup: Counter = Counter()
        self.pinned = 0

    def __reduce__(self) -> tuple:  # a copy (copy, pickle) counts its tasks afresh
        return _rebuilt, (list(self),)

    def add(self, task: Task) -> None:
        """Queue a released or returned task in its place."""
        if self and release_order(self[-1]) > release_order(task):
            list.insert(self, bisect.bisect_right(self, release_order(task), key=release_order), task)
        else:
            list.append(self, task)
        self._count(task, 1)

    def withdraw(self, task: Task) -> None:
        """Take ``task`` out of the queue (it failed while pending); no-op if not queued."""
        if task in self:
            list.remove(self, task)
            self._count(task, -1)

    def take_out(self, gone: set[Task]) -> None:
        """Take out the tasks in ``gone`` (every one queued), keeping the order of the rest."""
        if len(gone) > FEW_GONE:
            list.__setitem__(self, slice(None), [t for t in self if t not in gone])
        else:
            for task in gone:
                i = bisect.bisect_left(self, release_order(task), key=release_order)
                if i < len(self) and self[i] is task:
                    list.__delitem__(self, i)
                else:  # (not where its release puts it: a task's release time changed while queued)
                    list.remove(self, task)
        for task in gone:
            self._count(task, -1)

    def waiting_at(self, pickups: Iterable[str]) -> int:
        """How many of the tasks wait at one of ``pickups``."""
        return sum(self.at_pickup[p] for p in pickups)

    def _count(self, task: Task, step: int) -> None:
        self.at_pickup[task.pickup] += step
        if task.pinned_agv is not None:
            self.pinned += step

    def _unkept(self, *args: Any, **kwargs: Any) -> Any:
        raise TypeError("PendingTasks changes through add, withdraw and take_out (they keep its counts)")

    append = extend = insert = remove = pop = clear = sort = reverse = _unkept
    __setitem__ = __delitem__ = __iadd__ = __imul__ = _unkept


def _rebuilt(tasks: list[Task]) -> PendingTasks:
    queue = PendingTasks()
    for task in tasks:
        queue.add(task)
    return queue
