"""The coordinator's queue of pending tasks (:class:`agvfleet.pending.PendingTasks`)."""

from __future__ import annotations

import copy
import pickle
from collections import Counter

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agvfleet.domain import Task
from agvfleet.pending import FEW_GONE, PendingTasks, release_order

PORTS = ("P1", "P2", "P3")

# one step on the queue: add a task (release time, pickup, pinned), withdraw the k-th queued
# task (or one not queued), or take out a set of queued tasks (by their places, mod the length)
steps = st.one_of(
    st.tuples(st.just("add"), st.integers(0, 20), st.sampled_from(PORTS), st.booleans()),
    st.tuples(st.just("withdraw"), st.integers(0, 50)),
    st.tuples(st.just("take_out"), st.lists(st.integers(0, 50), min_size=1, max_size=2 * FEW_GONE)),
)


def _assert_kept(queue: PendingTasks, tasks: list[Task]) -> None:
    assert list(queue) == sorted(tasks, key=release_order)
    assert +queue.at_pickup == Counter(t.pickup for t in tasks) and min(queue.at_pickup.values(), default=0) >= 0
    assert queue.pinned == sum(t.pinned_agv is not None for t in tasks)
    for ports in ((), ("P1",), ("P2", "P3"), PORTS):
        assert queue.waiting_at(ports) == sum(t.pickup in ports for t in tasks)


@settings(max_examples=200, deadline=None)
@given(st.lists(steps, max_size=60))
def test_the_queue_keeps_release_order_and_its_counts_through_any_changes(ops):
    queue, tasks, made = PendingTasks(), [], 0
    for op in ops:
        if op[0] == "add":  # (release times tie often: then the task id decides)
            _, release, pickup, pinned = op
            made += 1
            task = Task(f"G{made}", pickup, "D", release_s=float(release), pinned_agv="AGV1" if pinned else None)
            queue.add(task)
            tasks.append(task)
        elif op[0] == "withdraw":
            outside = Task("X", "P1", "D", release_s=0.0)  # never queued: a no-op
            task = tasks[op[1] % len(tasks)] if tasks else outside
            queue.withdraw(task)
            queue.withdraw(outside)
            if task in tasks:
                tasks.remove(task)
        elif tasks:
            gone = {tasks[k % len(tasks)] for k in op[1]}  # (more than FEW_GONE: one pass)
            queue.take_out(gone)
            tasks = [t for t in tasks if t not in gone]
        _assert_kept(queue, tasks)
    for twin in (copy.copy(queue), pickle.loads(pickle.dumps(queue))):
        assert type(twin) is PendingTasks and [t.task_id for t in twin] == [t.task_id for t in queue]
        assert twin.at_pickup == queue.at_pickup and twin.at_pickup is not queue.at_pickup
        assert twin.pinned == queue.pinned


def test_a_task_queued_out_of_its_place_is_still_taken_out():
    # take_out finds a task by bisection on its release; should a release time change while it
    # waits (nothing in agvfleet changes one), it is looked for in the whole queue
    queue = PendingTasks()
    early, late = Task("G1", "P1", "D", release_s=1.0), Task("G2", "P2", "D", release_s=2.0)
    queue.add(early)
    queue.add(late)
    early.release_s = 3.0
    queue.take_out({early})
    assert list(queue) == [late] and +queue.at_pickup == Counter({"P2": 1})


def test_the_lists_own_changes_are_refused():
    queue = PendingTasks()
    task = Task("G1", "P1", "D", release_s=0.0)
    queue.add(task)
    changes = [lambda: queue.append(task), lambda: queue.extend([task]), lambda: queue.insert(0, task),
               lambda: queue.remove(task), queue.pop, queue.clear, queue.sort, queue.reverse,
               lambda: queue.__setitem__(0, task), lambda: queue.__delitem__(0),
               lambda: queue.__iadd__([task]), lambda: queue.__imul__(2)]
    for change in changes:
        with pytest.raises(TypeError, match="add, withdraw and take_out"):
            change()
    assert list(queue) == [task] and queue.at_pickup == Counter({"P1": 1})
    assert type(queue[:1]) is list  # (a slice is a plain list to read)
