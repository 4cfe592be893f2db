"""Mesa agents of the fleet's floor: AGVs and ports (the coordinator is in :mod:`agvfleet.coordinator`).

Where the paper's controller levels live:

* **L0.0** (micro-controller: motion on one arc) -- :meth:`AGV.traverse`: the drive
  on one arc, timed by the ground-truth physics (:mod:`agvfleet.physics`).
* **L0.1** (on-board computer: reports to L1) -- :meth:`AGV.report`: one
  :class:`agvfleet.domain.Report` on every change of state and after every arc: where
  it is, what it does, its battery gauge, the arc and the time it took. Never the
  physics' true cost.
* **L1** (PC: paths, tasks, traffic) -- :class:`agvfleet.coordinator.Coordinator`, and
  the traffic rule (:mod:`agvfleet.traffic`) that says when each AGV may move.

An AGV is a state machine (:class:`agvfleet.domain.AgvState`) run as one simpy
process: each state has a handler (a generator) that returns the next state. It
obeys the L1's commands through its :class:`Link` (a task, a charger, take the task
away); how it moves from node to node is the traffic rule's business.

Example
-------
>>> from agvfleet.model import FleetModel
>>> from agvfleet.scenario import load_builtin
>>> model = FleetModel(load_builtin("paper-fig"), seed=1)
>>> agv = model.agvs["AGV1"]
>>> agv.state, agv.node
(<AgvState.IDLE: 'idle'>, 'n7')
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Callable, Generator

import mesa
import simpy

from agvfleet.domain import AgvState, DriveEnd, Report, Task, WakeReason
from agvfleet.events import CHARGER_CHECK_S, REFUSE_S, obstacle_s
from agvfleet.physics import Vehicle

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.model import FleetModel
    from agvfleet.scenario import VehicleSpec

IDLE, TO_PICKUP, LOADING, TO_DROPOFF = AgvState.IDLE, AgvState.TO_PICKUP, AgvState.LOADING, AgvState.TO_DROPOFF
UNLOADING, TO_CHARGER, CHARGING, HALTED = AgvState.UNLOADING, AgvState.TO_CHARGER, AgvState.CHARGING, AgvState.HALTED
BROKEN = AgvState.BROKEN
STATES = tuple(AgvState)

#: Seconds until an operator tows a halted AGV off the floor (its nodes become free).
TOW_S = 120.0
#: Seconds an operator needs to lift a boxed-in AGV to another node.
LIFT_S = 60.0


class Port(mesa.Agent):
    """A load/unload station on a port node.

    Parameters
    ----------
    node : str
        The port's node id.
    load_s, unload_s : float
        Service times in seconds.
    """

    def __init__(self, model: "FleetModel", node: str, load_s: float, unload_s: float):
        super().__init__(model)
        self.node = node
        self.load_s = load_s
        self.unload_s = unload_s
        self.queue: dict[str, Task] = {}  # released tasks waiting here for pickup, by id
        self.loaded_ids: list[str] = []  # every load handed out, in order
        self.unloads = 0

    @property
    def loads(self) -> int:
        """Loads handed out so far."""
        return len(self.loaded_ids)

    def release(self, task: Task) -> None:
        """``task`` is released: its load waits here (the live page shows the queue)."""
        self.queue[task.task_id] = task

    def withdraw(self, task: Task) -> None:
        """``task`` ended before its load was picked up (it failed)."""
        self.queue.pop(task.task_id, None)

    def load(self, task: Task) -> float:
        """Hand the load of ``task`` to an AGV; returns the service time (s)."""
        self.queue.pop(task.task_id, None)
        self.loaded_ids.append(task.task_id)
        return self.load_s

    def unload(self, task: Task) -> float:
        """Take the load of ``task`` off an AGV; returns the service time (s)."""
        self.unloads += 1
        return self.unload_s


class Link:
    """The L1 controller's command channel to one AGV (what a radio link carries down).

    The controller holds links, never AGV objects: it cannot read a vehicle's battery or
    physics, only what the AGV reports.
    """

    __slots__ = ("_agv", "agv_id")

    def __init__(self, agv: "AGV"):
        self._agv = agv
        self.agv_id = agv.agv_id

    def assign(self, task: Task) -> None:
        """Serve ``task`` (it is woken if it waits idle)."""
        self._agv.task = task
        self._agv.wake(WakeReason.ASSIGN)

    def withdraw(self, task: Task) -> None:
        """``task`` goes to another AGV: stop at the next node and become free."""
        agv = self._agv
        if agv.task is task:
            agv.task = None
            agv.model.traffic_rule.dropped(agv)

    def send_to_charger(self, charger: str, stop_at: float | None = None) -> None:
        """Drive to ``charger`` (reserved for it) and charge (to ``stop_at``; None: ``charge_to``)."""
        self._agv.charger = charger
        self._agv.charge_stop_at = stop_at
        self._agv.charge_wait = False

    def dwell(self, node: str) -> None:
        """Idle: wait on ``node`` -- drive on toward it this round, as the traffic rule lets it."""
        self._agv.model.traffic_rule.dwell_to[self.agv_id] = node

    def wait_for_charger(self) -> None:
        """Every charger is taken: wait, and look again now and then."""
        self._agv.charge_wait = True

    def unplug(self, why: str) -> None:
        """Charged enough (``charge_enough``, or by opportunity): stop charging now and be idle (``why`` for the record)."""
        agv = self._agv
        agv.unplug_why = why
        agv.wake(WakeReason.UNPLUG)

    def wake(self, reason: WakeReason) -> None:
        """Wake the AGV if it waits idle (a charger freed up, ...)."""
        self._agv.wake(reason)


class AGV(mesa.Agent):
    """One automated guided vehicle (L0.0 drive + L0.1 reports), a state machine.

    Parameters
    ----------
    spec : VehicleSpec
        Id, start node, initial SoC (charge fraction) and tyre wear.
    """

    def __init__(self, model: "FleetModel", spec: "VehicleSpec"):
        super().__init__(model)
        self.agv_id = spec.id
        self.node: str | None = spec.at
        self.vehicle_type = model.scenario.vehicle_type(spec.type)  # its datasheet
        self.physics = model.physics_for(spec.type)  # L0.0: the truth of its own drive
        self.vehicle = Vehicle(battery=self.vehicle_type.battery(spec.soc, spec.battery_health),
                               tyre_wear=spec.tyre_wear, driven_s=math.inf)  # a plant running: drivetrains warm
        self.reported_soc = spec.soc  # what the battery gauge last told the L1
        self.state = IDLE
        self.task: Task | None = None
        self.carrying, self.payload = False, 0.0
        self.charger: str | None = None  # the charger the L1 sent it to
        self.charge_wait = False  # the L1 told it to wait for a charger
        self.charge_stop_at: float | None = None  # the SoC the L1 set its charger to stop at
        self.unplug_why: str | None = None  # the L1 took it off its charger, and why
        self.plugged: tuple[float, float] | None = None  # on its charger: (since s, s until it stops)
        self.path, self.path_i = [], 0  # the route it follows (nodes), and how far along it is
        self.next_leg: tuple[str, ...] = ()  # the planned pickup -> dropoff leg, while going to pick up
        self.lift_to: str | None = None
        self.wait_s = self.unreported_wait_s = 0.0  # seconds waited for nodes, in all; those not yet in a record
        self.waiting_since: float | None = None  # when the wait going on now began
        self.traversals = 0
        #: the arc being driven: (from, to, start_s, soc_start, wait_s before it), else None
        self.on_arc: tuple[str, str, float, float, float] | None = None
        self.arrive_s = 0.0  # when the arc it drives (or drove last) ends: the AGV behind it keeps its distance
        self.fault_s: float | None = None  # a breakdown due (its repair time, s): taken at the next node
        self.failed_charger: str | None = None  # a charger that gave no current, not yet reported
        self._wake: simpy.Event | None = None  # set only while the AGV waits, idle
        self.link = Link(self)
        self._handlers: dict[AgvState, Callable[[], Generator]] = {
            IDLE: self._idle, TO_PICKUP: self._to_pickup, LOADING: self._loading, TO_DROPOFF: self._to_dropoff,
            UNLOADING: self._unloading, TO_CHARGER: self._to_charger, CHARGING: lambda: _charge(self),
        }
        model.traffic_rule.place(self, spec.at)
        model.coordinator.register(self.link, self.make_report(), self.vehicle_type)
        self.process = model.env.process(self._run())

    # ------------------------------------------------------------- reporters
    @property
    def soc(self) -> float:
        return self.vehicle.battery.soc

    @property
    def level(self) -> float:
        return self.vehicle.battery.level

    @property
    def route(self) -> list[str]:
        """Nodes still ahead on the current plan."""
        return self.path[self.path_i:]

    @property
    def parked(self) -> bool:
        return self.state == IDLE and self.task is None and self._wake is not None

    @property
    def goal(self) -> str | None:
        """Where it drives to now: its pickup, dropoff or charger (None when it does not drive)."""
        if self.state == TO_PICKUP and self.task is not None:
            return self.task.pickup
        if self.state == TO_DROPOFF and self.task is not None:
            return self.task.dropoff
        if self.state == TO_CHARGER:
            return self.charger
        return None

    def __str__(self) -> str:
        return self.agv_id

    def make_report(self, **traversal) -> Report:
        """The :class:`Report` of what it does now (``traversal``: the extra fields after an arc)."""
        task = self.task
        return Report(self.agv_id, self.model.env.now, self.state, self.node, self.reported_soc,
                      task.task_id if task is not None else None, **traversal)

    def report(self) -> None:
        """L0.1: tell the L1 where the AGV is and what it does now."""
        self.model.coordinator.report(self.make_report())

    # ----------------------------------------------------------- commands
    def wake(self, reason: WakeReason = WakeReason.ASSIGN) -> None:
        """Wake an AGV that waits idle (a new task, a nudge, a free charger, a lift, a move)."""
        if self._wake is not None and not self._wake.triggered:
            self._wake.succeed(reason)

    def doze(self, timeout_s: float | None = None) -> Generator:
        """Wait idle until woken (or ``timeout_s`` passed); returns the :class:`WakeReason` (None: timeout)."""
        env = self.model.env
        self._wake = env.event()
        if timeout_s is not None:
            reason = yield self._wake | env.timeout(timeout_s)
            reason = next(iter(reason.values()), None)
        else:
            reason = yield self._wake
        self._wake = None
        return reason

    def wait_idle(self) -> Generator:
        """Wait, doze until woken, for the traffic rule: the time goes on its next record."""
        self.waiting_since = self.model.env.now
        yield from self.doze()
        self.stop_waiting()

    def stop_waiting(self) -> None:
        """A wait (begun at ``waiting_since``) is over: its time goes on the AGV's next record."""
        self.unreported_wait_s += self.model.env.now - self.waiting_since
        self.waiting_since = None

    def end_waits(self, why: str) -> None:
        """The waiting so far is followed by no traversal (its task went, it was lifted, the run
        ends): record it as a ``wait`` event so that no second of it is lost."""
        if self.waiting_since is not None:
            self.unreported_wait_s += self.model.env.now - self.waiting_since
            self.waiting_since = self.model.env.now
        waited, self.unreported_wait_s = self.unreported_wait_s, 0.0
        if waited > 0.0:
            self.wait_s += waited
            self.model.record_event("wait", self, self.node, f"{waited:.6f} s, {why}")

    def follow(self, path: list[str]) -> None:
        """Take ``path`` (nodes, from the current one) as the route to drive."""
        self.path = path
        self.path_i = 1 if path else 0

    def request_lift(self, target: str) -> None:
        """An operator will carry this (idle) AGV to ``target`` (reserved for it)."""
        self.lift_to = target
        self.model.coordinator.report(Report(self.agv_id, self.model.env.now, self.state, None,
                                             self.reported_soc, None))
        self.wake(WakeReason.LIFT)

    def break_down(self, repair_s: float) -> bool:
        """A fault (the truth, :mod:`agvfleet.events`): the AGV stops at the next node it stands on
        and is repaired ``repair_s`` later. False when it is halted, broken or due to break already."""
        if self.state == HALTED or self.state == BROKEN or self.fault_s is not None:
            return False
        self.fault_s = float(repair_s)
        self.wake(WakeReason.FAULT)
        return True

    # ------------------------------------------------------------ process
    def _run(self) -> Generator:
        handlers = self._handlers
        while self.state != HALTED:
            if self.fault_s is not None:
                yield from _broken(self)
                continue
            self.state = yield from handlers[self.state]()

    def _idle(self) -> Generator:
        """One round idle: be lifted, take a task or a charger, or wait as the traffic rule says."""
        if self.lift_to is not None:
            yield from self.lifted()
            return IDLE
        if self.task is not None:
            return TO_DROPOFF if self.task.loaded else TO_PICKUP
        self.charge_wait = False
        if self.failed_charger is not None:  # the L1 learns the charger gave no current, then answers
            report, self.failed_charger = self.make_report(failed_charger=self.failed_charger), None
            self.model.coordinator.report(report)
        else:
            self.report()  # the L1 answers with a charger, a task, or nothing
        if self.charger is not None:
            return TO_CHARGER
        if self.task is not None or self.lift_to is not None:
            return IDLE
        yield from self.model.traffic_rule.idle(self, self.charge_wait)
        return HALTED if self.state == HALTED else IDLE

    def _drive_outcome(self, arrived: bool, task: Task | None, next_state: AgvState) -> AgvState:
        if arrived:
            return next_state
        if self.state == HALTED:
            return HALTED
        if task is not None and self.task is task:
            return self.state  # lifted on the way: carry on from where it was put down
        return IDLE

    def _to_pickup(self) -> Generator:
        task = self.task
        self.report()
        rule = self.model.traffic_rule
        if rule.plans_legs:
            self.next_leg = tuple(self.model.coordinator.plan(self.agv_id, task.pickup, task.dropoff, set()))
        arrived = yield from rule.drive_to(self, task.pickup, task)
        self.next_leg = ()
        return self._drive_outcome(arrived, task, LOADING)

    def _loading(self) -> Generator:
        task = self.task
        self.report()
        self.model.traffic_rule.busy(self)
        yield self.model.env.timeout(self.model.ports[task.pickup].load(task))
        self.carrying = True
        self.payload = task.load
        return TO_DROPOFF

    def _to_dropoff(self) -> Generator:
        task = self.task
        self.report()
        arrived = yield from self.model.traffic_rule.drive_to(self, task.dropoff, task)
        return self._drive_outcome(arrived, task, UNLOADING)

    def _unloading(self) -> Generator:
        task = self.task
        self.report()
        self.model.traffic_rule.busy(self)
        yield self.model.env.timeout(self.model.ports[task.dropoff].unload(task))
        self.carrying = False
        self.task = None
        return IDLE

    def _to_charger(self) -> Generator:
        self.report()
        arrived = yield from self.model.traffic_rule.drive_to(self, self.charger, None)
        if not arrived:
            self.charger = None
            return HALTED if self.state == HALTED else IDLE
        return CHARGING

    # --------------------------------------------------------------- moves
    def lifted(self) -> Generator:
        """An operator carries this AGV to ``lift_to`` (reserved for it) to clear a jam."""
        target, self.lift_to = self.lift_to, None
        model = self.model
        self.end_waits("then an operator lifted it")
        model.record_event("lift", self, self.node, f"operator moves it to {target}")
        model.traffic_rule.lifted_off(self, self.node, target)
        self.node = None
        self.report()
        yield model.env.timeout(LIFT_S)
        self.node = target
        if self.state != IDLE:  # an idle AGV reports on its next round, right away
            self.report()

    def traverse(self, u: str, v: str, task: Task | None) -> Generator:
        """L0.0: drive the arc u -> v (this AGV holds u, and v or the right to follow the AGV that
        drives off it); L0.1: report. Returns how the drive ended (:class:`DriveEnd`): ``ARRIVED``
        at ``v``, ``HALTED`` (its battery emptied on the way), or ``REFUSED`` (the arc was closed,
        or its motors cannot move it over the arc's floor: it stays on ``u``, see :func:`_refuse`).

        The traversal's ``wait_s`` is all the waiting for nodes since the last one (also
        attempts that ended in a detour, a back-off or a dropped task)."""
        model = self.model
        env = model.env
        length_cm, surface = model.arc_data[u, v]
        load = self.payload if self.carrying else 0.0
        yield from _keep_distance(self, length_cm, surface, load)
        extra_s = 0.0
        if model.floor_events is not None:  # the floor changes (agvfleet.events: the truth)
            now = model.floor_events.arc_now(u, v, env.now)
            if now.closed:
                return (yield from _refuse(self, u, v))
            surface = now.surface
            extra_s = obstacle_s(self.physics, self.vehicle, length_cm, now, load)
        drive = self.physics.drive(self.vehicle, length_cm, surface, model.noise, load=load, obstacle_s=extra_s,
                                   stop_stalled=model.config.traffic == "pibt")
        if drive is None:  # its motors cannot move it over this floor: its stall detection stops it
            return (yield from _refuse(self, u, v, stalled_on=surface, load=load))
        wait_s, self.unreported_wait_s = self.unreported_wait_s, 0.0
        start = env.now
        self.arrive_s = start + drive.duration_s
        model.traffic_rule.set_off(self)  # under way: an AGV asking for u may follow it now
        if task is None and self.state == IDLE:  # the L1 would take it for still on u
            model.coordinator.report(self.make_report(heading=v))
        self.wait_s += wait_s  # counted now: the run may stop while the arc is driven
        self.on_arc = (u, v, start, drive.soc_start, wait_s)
        yield env.timeout(drive.duration_s)
        if not drive.completed:
            self.on_arc = None
            model.record_traversal(self, u, v, start, drive, math.nan, wait_s, task, False)
            _halt(self, u, v)
            return DriveEnd.HALTED
        on_arc_s = drive.duration_s
        entry = model.traffic_rule.entry(self)
        if entry is not None:  # the AGV ahead has not left v yet (slower than expected, or halted): it stops short
            yield entry
            on_arc_s = env.now - start  # (in its row; the L1 hears the drive's own time, not the stop)
        self.on_arc = None
        self.node = v
        self.traversals += 1
        self.reported_soc = drive.soc_end
        model.traffic_rule.arrived(self, u, v)
        # L0.1 report: the arc, the observed time, the battery, the load -- never the true cost
        predicted_s = model.coordinator.report(self.make_report(arc=(u, v), observed_s=drive.duration_s,
                                                                soc_start=drive.soc_start, load=load))
        if on_arc_s != drive.duration_s:
            drive = dataclasses.replace(drive, duration_s=on_arc_s)
        model.record_traversal(self, u, v, start, drive, predicted_s, wait_s, task, True)
        return DriveEnd.ARRIVED


# ------------------------------------------------------------ sub-behaviours
def _keep_distance(agv: AGV, length_cm: float, surface: float, load: float) -> Generator:
    """Following the AGV that drives off the node ``agv`` drives to (the traffic rule's platoon),
    ``agv`` sets off no sooner than it expects (the noise-free drive time of its arc) to arrive after
    that one has left; the time until then is a wait."""
    env = agv.model.env
    ahead = agv.model.traffic_rule.ahead(agv)
    if ahead is None:
        return
    start = ahead.arrive_s - agv.physics.expected_traversal_s(agv.vehicle, length_cm, surface, load)
    if start > env.now:
        agv.waiting_since = env.now
        yield env.timeout(start - env.now)
        agv.stop_waiting()


def _charge(agv: AGV) -> Generator:
    """The ``charging`` state of ``agv`` on its charger: charge to the SoC the L1 set (else the
    scenario's ``charge_to``), or find after ``CHARGER_CHECK_S`` that no current flows and say so;
    returns the next state (idle)."""
    model = agv.model
    env = model.env
    agv.report()
    model.traffic_rule.busy(agv)
    battery = agv.vehicle.battery
    start = env.now
    events = model.floor_events
    if events is not None and events.charger_out(agv.charger, start):
        yield env.timeout(CHARGER_CHECK_S)  # no current flows: the AGV gives up and says so
        model.record_event("charger_out", agv, agv.charger, f"no current after {CHARGER_CHECK_S:.0f} s, "
                           f"soc={battery.soc:.4f}")
        agv.failed_charger, agv.charger = agv.charger, None
        return IDLE
    charge_to = agv.charge_stop_at if agv.charge_stop_at is not None else model.config.charge_to
    duration = max(0.0, (charge_to - battery.soc) / battery.charge_rate_per_s)
    queued = model.coordinator.queue_wait_s.get(agv.agv_id, 0.0)
    model.record_event("charge_start", agv, agv.charger, f"soc={battery.soc:.4f}, queued {queued:.1f} s")
    agv.unplug_why = None
    end = start + duration  # the L1 may take it off early: doze until the stop (a timeout: None), or until unplugged
    agv.plugged = (start, duration)
    while (yield from agv.doze(end - env.now)) is not None and agv.unplug_why is None:
        pass  # woken for something else: charge on
    # the charger itself (L0) stops at charge_to
    battery.charge(duration if agv.unplug_why is None else env.now - start)
    agv.plugged = None
    agv.reported_soc = battery.soc
    why = "" if agv.unplug_why is None else f", taken off: {agv.unplug_why}"
    agv.unplug_why = None
    model.record_event("charge_end", agv, agv.charger, f"soc={battery.soc:.4f} after {env.now - start:.1f} s{why}")
    agv.charger = None
    return IDLE


def _broken(agv: AGV) -> Generator:
    """Broken down where it stands: ``agv`` blocks its node, reports the fault (its task goes back
    to the L1; a load on board is returned to its pickup by the operator), waits for the
    repair, then is idle again."""
    repair_s, agv.fault_s = agv.fault_s, None
    model = agv.model
    agv.end_waits("then it broke down")
    agv.state = BROKEN
    model.traffic_rule.broken(agv)
    model.record_event("breakdown", agv, agv.node, f"repair {repair_s:.1f} s"
                       + (", its load returned to the pickup" if agv.carrying else ""))
    agv.report()
    agv.task, agv.charger, agv.carrying, agv.payload, agv.next_leg = None, None, False, 0.0, ()
    yield model.env.timeout(repair_s)
    model.record_event("repaired", agv, agv.node, f"after {repair_s:.1f} s")
    agv.state = IDLE  # it reports on its next round, right away


def _refuse(agv: AGV, u: str, v: str, stalled_on: float | None = None, load: float = 0.0) -> Generator:
    """The arc ``u -> v`` is closed: ``agv`` sees it at the tail, does not drive it, and reports
    it (``REFUSED``: still on ``u``; the ``REFUSE_S`` spent looking count as waiting).

    ``stalled_on``: the arc's friction, which its motors cannot move it over now (carrying
    payload fraction ``load``): it pushes in place, drawing the stall current, until its stall detection stops it
    after ``REFUSE_S``, and reports the arc refused as if closed (under ``pibt``, which routes
    round a refused arc; under ``reserve`` it pushes on until its pack is flat, as it always did)."""
    env = agv.model.env
    yield env.timeout(REFUSE_S)
    agv.unreported_wait_s += REFUSE_S
    if stalled_on is None:
        agv.model.record_event("arc_refused", agv, f"{u}->{v}", "closed: not driven")
    else:
        agv.reported_soc = agv.physics.push_stalled(agv.vehicle, stalled_on, REFUSE_S, load)
        agv.model.record_event("stalled", agv, f"{u}->{v}", f"its motors cannot move it over friction "
                               f"{stalled_on:g}: stopped on {u} after {REFUSE_S:g} s, soc={agv.reported_soc:.4f}")
    agv.model.coordinator.report(agv.make_report(refused_arc=(u, v)))
    return DriveEnd.REFUSED


def _halt(agv: AGV, u: str, v: str) -> None:
    """``agv``'s battery emptied on the arc ``u -> v``: it halts there, says so, and an operator
    tows it off the floor ``TOW_S`` later."""
    agv.state = HALTED
    agv.model.record_event("halt", agv, f"{u}->{v}", f"battery empty, soc={agv.vehicle.battery.soc:.4f}, "
                                                     f"the L1 believed soc={agv.reported_soc:.4f}")
    agv.report()
    agv.task = None
    agv.charger = None
    agv.model.env.process(_tow(agv, u, v))


def _tow(agv: AGV, u: str, v: str) -> Generator:
    yield agv.model.env.timeout(TOW_S)
    agv.model.traffic_rule.towed(agv, u, v)
    agv.node = None
    agv.model.record_event("towed", agv, f"{u}->{v}", "off the floor")
