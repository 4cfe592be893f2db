"""Checks every fleet run must pass, shared by the test modules.

* :func:`assert_invariants` -- no two AGVs on a node, no head-on drive, every task ended
  (or open at ``until``), a failed task says why, no task served twice, honest wait totals,
  and one consistent story per AGV in the records.
* :func:`assert_records_tell_one_story` -- per AGV, traversal rows never overlap and chain
  (each starts where the one before ended) except across an operator's lift.
"""

from __future__ import annotations

from collections import defaultdict

import pytest

from agvfleet.agents import TOW_S
from agvfleet.model import FleetModel


def occupancy(result, fleet_start: dict[str, str]) -> dict[str, list[tuple[float, float, str]]]:
    """Node -> [(from_s, to_s, agv)] reconstructed from the traversal and lift records.

    An AGV holds the node it drives to from the start of that drive, and the node it
    leaves until it has arrived at the next one (block signalling). An operator's lift
    frees the AGV's node at once and holds the target from then on. A span is
    ``(from_s, to_s, agv, entered_s, leaving_s)``: when the drive into the node ended
    (None: it started there, or was put down), and when the row of the drive off it began,
    its wait included (None: it did not leave by a drive) -- for :func:`following`.
    """
    spans = defaultdict(list)
    moves = defaultdict(list)  # agv -> (time, order, kind, from, to, row)
    for r in result.traversals.itertuples(index=False):
        moves[r.agv_id].append((r.end_s - r.observed_s, 1, "drive", r._3, r.to, r))
    lifts = result.events[result.events.kind == "lift"]
    for r in lifts.itertuples(index=False):
        moves[r.agv_id].append((r.time_s, 0, "lift", r.node, r.detail.rsplit(" ", 1)[-1], r))
    for agv, start in fleet_start.items():
        node, since, entered = start, 0.0, None
        for t, _, kind, frm, to, r in sorted(moves[agv], key=lambda m: (m[0], m[1])):
            assert frm == node, f"{agv} left {frm} at {t:.3f} but was on {node}"
            if kind == "lift":
                spans[node].append((since, t, agv, entered, None))
                node, since, entered = to, t, None
            elif r.completed:
                spans[node].append((since, r.end_s, agv, entered, r.start_s))
                node, since, entered = to, t, r.end_s
            else:  # halted mid-arc: holds both ends until towed away
                spans[node].append((since, r.end_s + TOW_S, agv, entered, r.start_s))
                spans[to].append((t, r.end_s + TOW_S, agv, float("inf"), None))  # (it never got there)
                node = None
                break
        if node is not None:
            spans[node].append((since, float("inf"), agv, entered, None))
    return spans


def following(before: tuple, after: tuple, eps: float = 1e-9) -> bool:
    """``after`` drove onto the node behind ``before`` (PIBT's platoon): ``before`` was on its
    way off it (its next row had begun) when ``after`` set off toward it, and had left it
    (arrived at its next node) by the time ``after`` arrived."""
    _, left_s, _, _, leaving_s = before
    arrived_s = after[3]
    return leaving_s is not None and arrived_s is not None and leaving_s <= after[0] + eps \
        and left_s <= arrived_s + eps


def assert_invariants(model: FleetModel, result) -> None:
    eps = 1e-9
    starts = {v.id: v.at for v in model.vehicle_specs}
    for node, spans in occupancy(result, starts).items():
        spans.sort()
        for a, b in zip(spans, spans[1:]):
            assert b[0] >= a[1] - eps or following(a, b), f"{a[2]} and {b[2]} both on {node} at {b[0]:.3f}..{a[1]:.3f}"
    drives = defaultdict(list)
    for r in result.traversals.itertuples(index=False):
        drives[frozenset((r._3, r.to))].append((r.end_s - r.observed_s, r.end_s, r._3, r.agv_id))
    for arc, items in drives.items():
        for i, (s0, e0, frm0, agv0) in enumerate(items):
            for s1, e1, frm1, agv1 in items[i + 1:]:
                if frm0 != frm1 and agv0 != agv1:
                    assert s1 >= e0 - eps or s0 >= e1 - eps, f"head-on on {set(arc)}: {agv0} and {agv1}"
    tasks = result.tasks
    assert len(tasks) == len(model.tasks) == result.summary["tasks"]["total"]
    assert set(tasks["status"]) <= {"completed", "failed", "open"}
    assert (tasks.loc[tasks.status == "failed", "reason"].str.len() > 0).all(), "a failed task needs a reason"
    done = tasks[tasks.status == "completed"]
    assert (done.dropoff_s >= done.pickup_s).all() and (done.pickup_s >= done.release_s).all()
    soc = result.traversals[["soc_start", "soc_end"]].to_numpy()
    assert ((soc >= 0) & (soc <= 1)).all()
    if model.until_s is None:
        assert (tasks.status != "open").all()
    # a task is served once: one load per completed task (plus one per return after a halt)
    loads = defaultdict(int)
    for port in model.ports.values():
        for task_id in port.loaded_ids:
            loads[task_id] += 1
    returns = result.events[result.events.kind == "task_returned"].detail.value_counts().to_dict()
    for task_id in done.task_id:
        assert 1 <= loads[task_id] <= 1 + returns.get(task_id, 0), task_id
    waits = result.events[result.events.kind == "wait"].detail.str.split(" s, ").str[0].astype(float)
    assert result.summary["wait_time_s"] == pytest.approx(result.traversals.wait_s.sum() + waits.sum(), abs=1e-3)
    assert_records_tell_one_story(result)


def assert_records_tell_one_story(result) -> None:
    """Per AGV: its traversal rows (wait included) never overlap in time, and each starts
    where the one before ended, unless an operator lifted it in between."""
    eps = 1e-6
    lifts = result.events[result.events.kind == "lift"]
    lifted = {agv: sorted(group.time_s) for agv, group in lifts.groupby("agv_id")}
    for agv, rows in result.traversals.sort_values(["agv_id", "end_s"]).groupby("agv_id"):
        rows = list(rows.itertuples(index=False))
        for before, after in zip(rows, rows[1:]):
            assert after.start_s >= before.end_s - eps, f"{agv}: rows overlap at {after.start_s:.3f}"
            between = [t for t in lifted.get(agv, []) if before.end_s - eps <= t <= after.start_s + eps]
            if not between:
                assert before.to == after._3, f"{agv}: left {after._3} at {after.start_s:.3f} but was on {before.to}"
