"""The records the AGVs, the traffic rules and the L1 controller share.

* :class:`AgvState` -- the AGV's behaviour as a state machine (the states of
  :class:`agvfleet.agents.AGV`), and :class:`TaskStatus` -- a task's life.
* :class:`WakeReason` -- why an AGV waiting idle is woken (its traffic rule, the L1), and
  :class:`DriveEnd` -- how its drive on one arc ended (what its traffic rule hears back).
* :class:`Task` -- one transport task, as the L1 controller keeps it.
* :class:`Report` -- the one message an AGV sends its L1 controller (the paper's
  L0.1 -> L1 link): where it is, what it does, the SoC its battery gauge reads, and
  after each arc the arc and the time it took. Never the physics' true cost: the
  controller learns costs from these reports only.

Example
-------
>>> r = Report("AGV1", 12.5, AgvState.TO_PICKUP, "P5", 0.83, task_id="T1",
...            arc=("P24", "P5"), observed_s=1.21, soc_start=0.831)
>>> r.state == "to_pickup", r.is_traversal
(True, True)
>>> Task("T1", "P5", "P16", 0.0).status
<TaskStatus.PENDING: 'pending'>
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

__all__ = ["AgvState", "TaskStatus", "WakeReason", "DriveEnd", "Task", "Report", "DEFAULT_PAYLOAD"]

#: Payload fraction a task carries when its scenario entry gives no ``load`` (0 = empty, 1 = rated).
DEFAULT_PAYLOAD = 0.5


class AgvState(StrEnum):
    """What an AGV is doing (a ``str``: ``AgvState.IDLE == "idle"``, written as such)."""

    IDLE = "idle"
    TO_PICKUP = "to_pickup"
    LOADING = "loading"
    TO_DROPOFF = "to_dropoff"
    UNLOADING = "unloading"
    TO_CHARGER = "to_charger"
    CHARGING = "charging"
    HALTED = "halted"
    BROKEN = "broken"  # a fault: it stands still, blocking its node, until repaired (then idle)


#: States in which an AGV drives (toward a goal) or waits idle: a traffic rule may move it.
MOBILE_STATES = frozenset({AgvState.IDLE, AgvState.TO_PICKUP, AgvState.TO_DROPOFF, AgvState.TO_CHARGER})


class TaskStatus(StrEnum):
    """A task's life: pending -> assigned -> loaded -> completed, or failed (with a reason);
    ``open`` at the end of a run that stopped at ``until`` before the task ended."""

    PENDING = "pending"
    ASSIGNED = "assigned"
    LOADED = "loaded"
    COMPLETED = "completed"
    FAILED = "failed"
    OPEN = "open"


class AssignKind(StrEnum):
    """How a task came to its AGV: a row's ``kind`` in ``assignments.csv``."""

    ASSIGN = "assign"  # from the queue: its first AGV, or the next after one that returned it
    REASSIGN = "reassign"  # moved from an AGV that still held it, by the re-assignment rule


class WakeReason(StrEnum):
    """Why an AGV that waits idle (:meth:`agvfleet.agents.AGV.doze`) is woken (a ``str``)."""

    ASSIGN = "assign"  # the L1 gave it a task
    CHARGE = "charge"  # the L1 sends it to a charger
    CHARGER = "charger"  # a charger freed up: it may ask again
    DROP = "drop"  # the L1 took its task away
    DWELL = "dwell"  # the L1 has it wait elsewhere (a faster AGV takes its dwell point)
    FAULT = "fault"  # it broke down
    LIFT = "lift"  # an operator comes to lift it
    MOVE = "move"  # the traffic rule granted it an arc
    NUDGE = "nudge"  # an AGV needs the node it is parked on (``traffic: reserve``)
    PLAN = "plan"  # a joint plan let it go (:mod:`agvfleet.traffic.joint`)
    UNPLUG = "unplug"  # charged enough: the L1 takes it off its charger (``charge_enough``)


class DriveEnd(StrEnum):
    """How an AGV's drive on one arc (:meth:`agvfleet.agents.AGV.traverse`) ended."""

    ARRIVED = "arrived"  # it stands on the arc's head
    HALTED = "halted"  # its battery emptied on the way
    REFUSED = "refused"  # the arc was closed: it did not drive it and stands on the tail


@dataclass(eq=False)  # identity semantics: a task is one object, compared by identity
class Task:
    """A transport task: carry a load from ``pickup`` to ``dropoff`` (node ids).

    Times are in simulated seconds; ``cost_s`` is the believed completion time (s from
    ``decided_s``) of the decision that gave the task to ``agv_id``.
    """

    task_id: str
    pickup: str
    dropoff: str
    release_s: float
    pinned_agv: str | None = None
    agv_id: str | None = None
    assigned_s: float | None = None
    pickup_s: float | None = None
    dropoff_s: float | None = None
    status: TaskStatus = TaskStatus.PENDING
    reason: str = ""
    cost_s: float = math.inf
    decided_s: float = 0.0
    leg_base_s: float | None = None  # base-cost pickup -> dropoff time (for quick re-checks)
    load: float = DEFAULT_PAYLOAD  # payload fraction carried from pickup to dropoff
    zones_to_leave: tuple = ()  # loaded: its pickup's dead-end zones its AGV is still in (port caps)

    @property
    def loaded(self) -> bool:
        return self.pickup_s is not None

    @property
    def ended(self) -> bool:
        return self.status is TaskStatus.COMPLETED or self.status is TaskStatus.FAILED


@dataclass(frozen=True, slots=True)
class Report:
    """One L0.1 report of an AGV to its L1 controller.

    Parameters
    ----------
    agv_id : str
        Who reports.
    time_s : float
        When (simulated s).
    state : AgvState
        What it does from now on.
    node : str or None
        The node it stands on (None while an operator carries or tows it).
    soc : float
        State of charge its battery gauge reads, in [0, 1].
    task_id : str or None
        The task it serves.
    arc : (str, str) or None
        After a traversal: the arc just driven ...
    observed_s : float or None
        ... the time it took (s) ...
    soc_start : float or None
        ... the SoC when it began ...
    load : float
        ... and the payload fraction it carried (0: empty).
    refused_arc : (str, str) or None
        An arc the AGV found closed at its tail and did not drive (it stands on the tail).
    failed_charger : str or None
        A charger that delivered no current (the AGV reports ``idle`` on it, uncharged).
    heading : str or None
        An idle AGV sets off on an arc (pushed aside, parking, to a dwell point): the node it
        drives to (``node`` is the one it leaves; it reports again on arrival).
    """

    agv_id: str
    time_s: float
    state: AgvState
    node: str | None
    soc: float
    task_id: str | None = None
    arc: tuple[str, str] | None = None
    observed_s: float | None = None
    soc_start: float | None = None
    load: float = 0.0
    refused_arc: tuple[str, str] | None = None
    failed_charger: str | None = None
    heading: str | None = None

    @property
    def is_traversal(self) -> bool:
        """True when the report is the one sent after driving an arc."""
        return self.arc is not None
