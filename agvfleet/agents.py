"""Mesa agents of the fleet: AGVs, ports and the coordinator.

Where the paper's controller levels live:

* **L0.0** (micro-controller: motion on one arc) -- :meth:`AGV._traverse`: the drive
  on one arc, timed by the ground-truth physics (:mod:`agvfleet.physics`).
* **L0.1** (on-board computer: reports to L1) -- the report an AGV sends after
  each arc (:meth:`Coordinator.report`): arc, observed time, SoC, position. Never
  the physics' true cost.
* **L1** (PC: path planning, task assignment, inter-agent) -- :class:`Coordinator`:
  keeps one estimator per (AGV, arc) through :class:`agvfleet.planning.CostModel`,
  assigns and re-assigns tasks and plans paths with :class:`agvfleet.planning.Planner`.

AGVs are simpy processes with explicit states (:data:`STATES`). Time belongs to
simpy; the agents belong to Mesa (the model's ``agents`` and DataCollector).
"""

from __future__ import annotations

import bisect
import heapq
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Generator

import mesa
import numpy as np
import simpy

from agvfleet.physics import CHARGE_TO, DEFAULT_PAYLOAD, Battery, Vehicle
from agvfleet.planning import Candidate, CostModel, Decision, Planner, ReassignState, reassign_choice

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.model import FleetModel
    from agvfleet.scenario import CoordinatorConfig, VehicleSpec

IDLE, TO_PICKUP, LOADING, TO_DROPOFF, UNLOADING = "idle", "to_pickup", "loading", "to_dropoff", "unloading"
TO_CHARGER, CHARGING, HALTED = "to_charger", "charging", "halted"
STATES = (IDLE, TO_PICKUP, LOADING, TO_DROPOFF, UNLOADING, TO_CHARGER, CHARGING, HALTED)

#: Seconds an AGV waits for a node held by a moving AGV before it looks for a detour.
PATIENCE_S = 20.0
#: ... and for a node where an idle AGV is parked (it was asked to move aside).
PARKED_PATIENCE_S = 3.0
#: Seconds until an operator tows a halted AGV off the floor (its nodes become free).
TOW_S = 120.0
#: Detours an AGV may take in a row without driving an arc; then it waits (or has the
#: parked AGV in its way lifted) instead of trying yet another way round.
MAX_REPLANS = 2
#: A wait that nothing can shorten (no back-off, no lift possible) looks again at most this
#: many times its patience later: the run goes on cheaply until the jam clears or it ends.
MAX_BACKOFF = 64.0
#: Seconds an operator needs to lift a boxed-in AGV to the nearest free node.
LIFT_S = 60.0
#: A task is re-checked on its AGV's reports at most this often (s); idle AGVs trigger more.
RECHECK_EVERY_S = 10.0
#: An AGV becoming idle re-checks at most this many tasks it might take over (best bound first).
TAKEOVER_CHECKS = 3
#: ... among the tasks whose holder it might beat by the margin with this much slack on the
#: holder's believed remaining time (the holder may be slower than believed). 1.5 checks
#: many pairs that do not switch, but the switches it finds pay: with 100 AGVs on
#: grid:32x32 at 6 tasks/AGV-hour, 1.2 and 1.0 gave 2-8 % longer mean lead times (3 seeds;
#: ``python benchmarks/takeover_slack.py``).
TAKEOVER_SLACK = 1.5


@dataclass(eq=False)  # identity semantics: a task is one object, compared by identity
class Task:
    """A transport task: carry a load from ``pickup`` to ``dropoff`` (node ids)."""

    task_id: str
    pickup: str
    dropoff: str
    release_s: float
    pinned_agv: str | None = None
    agv_id: str | None = None
    assigned_s: float | None = None
    pickup_s: float | None = None
    dropoff_s: float | None = None
    status: str = "pending"  # pending | assigned | loaded | completed | failed | open
    reason: str = ""
    cost_s: float = math.inf  # estimated completion (duration from the decision), s
    decided_s: float = 0.0
    leg_base_s: float | None = None  # base-cost pickup -> dropoff time (for quick re-checks)
    load: float = DEFAULT_PAYLOAD  # payload fraction carried from pickup to dropoff

    @property
    def loaded(self) -> bool:
        return self.pickup_s is not None

    @property
    def ended(self) -> bool:
        return self.status in ("completed", "failed")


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
        return len(self.loaded_ids)

    def release(self, task: Task) -> None:
        self.queue[task.task_id] = task

    def withdraw(self, task: Task) -> None:
        self.queue.pop(task.task_id, None)

    def load(self, task: Task) -> float:
        """Hand the load of ``task`` to an AGV; returns the service time (s)."""
        self.queue.pop(task.task_id, None)
        self.loaded_ids.append(task.task_id)
        return self.load_s

    def unload(self, task: Task) -> float:
        self.unloads += 1
        return self.unload_s


class AGV(mesa.Agent):
    """One automated guided vehicle (L0.0 drive + L0.1 reports).

    Parameters
    ----------
    spec : VehicleSpec
        Id, start node, initial SoC (charge fraction) and tyre wear.
    """

    def __init__(self, model: "FleetModel", spec: "VehicleSpec"):
        super().__init__(model)
        self.agv_id = spec.id
        self.node: str | None = spec.at
        # a plant already running: drivetrains are warm (no cold-grease drag)
        self.vehicle = Vehicle(battery=Battery(soc=spec.soc), tyre_wear=spec.tyre_wear, driven_s=math.inf)
        self.reported_soc = spec.soc  # what the L1 knows of the battery: the last report
        self.state = IDLE
        self.task: Task | None = None
        self.carrying = False
        self.payload = 0.0
        self.replans = 0  # detours taken since the last arc driven
        self.charger: str | None = None
        self._path: list[str] = []  # the current plan and how far along it the AGV is
        self._path_i = 0
        self.next_leg: tuple[str, ...] = ()  # the planned pickup -> dropoff leg, while going to pick up
        self.nudged_by: str | None = None
        self.nudged_ahead = False
        self.lift_to: str | None = None
        self.wait_s = 0.0  # seconds waited for nodes, in all
        self.unreported_wait_s = 0.0  # ... not yet in a traversal record
        self.traversals = 0
        self._wake: simpy.Event | None = None  # set only while the AGV waits, idle
        self._waiting = False  # True only while it waits for a node
        if model.traffic.acquire(self, spec.at) is not None:
            raise ValueError(f"fleet: two AGVs start on node {spec.at}")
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
        return self._path[self._path_i:]

    @property
    def parked(self) -> bool:
        return self.state == IDLE and self.task is None and self._wake is not None

    def __str__(self) -> str:
        return self.agv_id

    # ----------------------------------------------------------- commands
    def wake(self, reason: str = "assign") -> None:
        """Wake an AGV that waits idle (a new task, a nudge, a free charger, a lift)."""
        if self._wake is not None and not self._wake.triggered:
            self._wake.succeed(reason)

    def nudge(self, requester: "AGV", ahead: bool = False) -> None:
        """Another AGV needs the node this one is parked on (``ahead``: moving onto its way,
        ahead of it, is allowed: nothing else is free)."""
        if self.parked:
            self.nudged_by = requester.agv_id
            self.nudged_ahead = ahead
            self.wake("nudge")

    def interrupt_wait(self, cause: tuple) -> bool:
        """Tell an AGV waiting for a node to back off or be lifted; False if it is not waiting."""
        if self._waiting and self.process.is_alive:
            self._waiting = False
            self.process.interrupt(cause)
            return True
        return False

    # ------------------------------------------------------------ process
    def _run(self) -> Generator:
        model = self.model
        coordinator = model.coordinator
        env = model.env
        while True:
            if self.state == HALTED:
                return
            if self.lift_to is not None:
                yield from self._lifted()
                continue
            if self.task is not None:
                yield from self._serve(self.task)
                continue
            waiting_for_charger = False
            if coordinator.needs_charge(self):
                charger = coordinator.reserve_charger(self)
                if charger is not None:
                    yield from self._charge(charger)
                    continue
                waiting_for_charger = True
            coordinator.agv_idle(self)
            if self.task is not None or self.lift_to is not None:
                continue
            bay = model.free_bay(self.node)
            if bay is not None:  # park off the port, where it blocks no one
                model.traffic.acquire(self, bay)
                model.record_event("park", self, self.node, f"to bay {bay}")
                yield from self._traverse(self.node, bay, None)
                continue
            self._wake = env.event()
            if waiting_for_charger:  # look again now and then: a charger may have freed
                reason = yield self._wake | env.timeout(PATIENCE_S)
                reason = next(iter(reason.values()), None)
            else:
                reason = yield self._wake
            self._wake = None
            if reason == "nudge" and self.task is None and self.lift_to is None:
                requester = model.agvs.get(self.nudged_by)
                self.nudged_by = None
                if requester is not None and model.traffic.waiting_for.get(requester) == self.node:
                    yield from self._step_aside(avoid_agv=requester.agv_id, ahead_ok=self.nudged_ahead)

    def _serve(self, task: Task) -> Generator:
        """Carry ``task`` out from wherever it stands (resumes after a lift)."""
        env = self.model.env
        coordinator = self.model.coordinator
        if not task.loaded:
            self.state = TO_PICKUP
            self.next_leg = tuple(coordinator.plan(self, task.pickup, task.dropoff, set()))
            arrived = yield from self._drive_to(task.pickup, task)
            self.next_leg = ()
            if not arrived:
                return
            self.state = LOADING
            coordinator.loading_started(self, task)
            yield env.timeout(self.model.ports[task.pickup].load(task))
            coordinator.task_loaded(self, task)
            self.carrying = True
            self.payload = task.load
        self.state = TO_DROPOFF
        arrived = yield from self._drive_to(task.dropoff, task)
        if not arrived:
            return
        self.state = UNLOADING
        yield env.timeout(self.model.ports[task.dropoff].unload(task))
        self.carrying = False
        self.task = None
        self.state = IDLE
        coordinator.task_completed(self, task)

    def _charge(self, charger: str) -> Generator:
        env = self.model.env
        self.state = TO_CHARGER
        arrived = yield from self._drive_to(charger, None)
        if not arrived:
            if self.state != HALTED:
                self.state = IDLE
                self.model.coordinator.release_charger(self, charger)
            return
        self.state = CHARGING
        battery = self.vehicle.battery
        start = env.now
        duration = max(0.0, (CHARGE_TO - battery.soc) / battery.charge_rate_per_s)
        self.model.record_event("charge_start", self, charger, f"soc={battery.soc:.4f}")
        yield env.timeout(duration)
        battery.charge(duration)  # the charger itself (L0) stops at CHARGE_TO
        self.reported_soc = battery.soc
        self.model.coordinator.costs.reset_condition(self.agv_id)  # its old slowness is gone
        self.model.record_event("charge_end", self, charger, f"soc={battery.soc:.4f} after {env.now - start:.1f} s")
        self.state = IDLE
        self.model.coordinator.release_charger(self, charger)

    def _drive_to(self, goal: str, task: Task | None) -> Generator:
        """Drive arc by arc to ``goal`` on the path the L1 plans.

        Returns True on arrival; False when the task was taken away (the AGV stops at
        its next node and becomes free), when it was lifted off by an operator, or when
        it halted.
        """
        coordinator = self.model.coordinator
        traffic = self.model.traffic
        avoid: set[str] = set()
        try:
            while self.node != goal:
                self._path = coordinator.plan(self, self.node, goal, avoid)
                self._path_i = 1
                avoid = set()
                while self._path_i < len(self._path):
                    nxt = self._path[self._path_i]
                    if task is not None and self.task is not task:
                        self.state = IDLE
                        return False
                    request = traffic.acquire(self, nxt)
                    if request is not None:
                        outcome, waited = yield from self._wait_for(request, nxt, task)
                        self.unreported_wait_s += waited
                        if self.state == HALTED:
                            return False
                        if outcome == "dropped" or outcome == "lifted":
                            if outcome == "dropped":
                                self.state = IDLE
                            return False
                        if outcome != "granted":
                            avoid = {nxt}  # re-plan, around the node if there is a way
                            break
                    ok = yield from self._traverse(self.node, nxt, task)
                    if not ok:
                        return False
                    self._path_i += 1
            if task is not None and self.task is not task:
                self.state = IDLE
                return False
            return True
        finally:
            self._path, self._path_i = [], 0

    def _wait_for(self, request: simpy.Event, node: str, task: Task | None) -> Generator:
        """Wait for a held node. Returns (outcome, seconds waited); outcome is 'granted',
        'replan' (patience ran out and a detour exists), 'backoff' (stepped aside to
        break a deadlock), 'lifted' (an operator moved it) or 'dropped' (its task was
        taken away meanwhile)."""
        model = self.model
        traffic = model.traffic
        env = model.env
        waited = 0.0
        backoff = 1.0  # grows while nothing can be done, so a jam nobody can clear costs little
        while True:
            if task is not None and self.task is not task:
                traffic.cancel(self, node)
                return "dropped", waited
            cycle = traffic.cycle_from(self)
            if cycle is not None:
                chosen, target, how = model.resolve_deadlock(cycle)
                if chosen is self:
                    traffic.cancel(self, node)
                    outcome = yield from self._leave(how, target, node)
                    return outcome, waited
                if chosen is not None and not chosen.interrupt_wait((how, target)) and how == "lift":
                    traffic.release(chosen, target)  # it moved on meanwhile: free the reserved node
                if chosen is None:
                    backoff = min(2.0 * backoff, MAX_BACKOFF)
            holder = traffic.holder.get(node)
            parked = holder is not None and holder.parked
            self._waiting = True
            t0 = env.now
            try:
                yield request | env.timeout(backoff * (PARKED_PATIENCE_S if parked else PATIENCE_S))
            except simpy.Interrupt as stop:
                self._waiting = False
                waited += env.now - t0
                traffic.cancel(self, node)
                how, target = stop.cause
                if how == "drop":
                    return "dropped", waited
                outcome = yield from self._leave(how, target, node)
                return outcome, waited
            self._waiting = False
            waited += env.now - t0
            if request.triggered:
                return "granted", waited
            # a detour only while detours have not kept failing (two detours blocked in turn
            # by parked AGVs would otherwise alternate for ever)
            detour = self.replans < MAX_REPLANS and model.coordinator.has_detour(self, node)
            holder = traffic.holder.get(node)
            if holder is not None and holder.parked:
                if model.free_neighbour(holder.node, avoid_agv=self.agv_id) is not None:
                    holder.nudge(self)
                elif not detour:
                    # boxed in: an operator moves it off the way; failing that, it drives
                    # ahead (a one-way loop), or is carried to where this AGV comes last
                    if model.lift(holder, avoid_agv=self):
                        pass
                    elif model.free_neighbour(holder.node, avoid_agv=self.agv_id, ahead_ok=True) is not None:
                        holder.nudge(self, ahead=True)
                    elif not model.lift(holder, avoid_agv=self, onto_route=True):
                        model.note_stuck(self, f"waits for {node} held by idle {holder.agv_id} "
                                               "and no free node is left to move that AGV to")
                        backoff = min(2.0 * backoff, MAX_BACKOFF)
            if detour:
                self.replans += 1
                traffic.cancel(self, node)
                return "replan", waited

    def _leave(self, how: str, target: str | None, waited_node: str) -> Generator:
        """Back off to ``target`` (a free neighbour) or be lifted there by an operator."""
        if how == "lift":
            self.lift_to = target
            yield from self._lifted()
            return "lifted"
        if target is None or not self.model.traffic.is_free(target):
            target = self.model.free_neighbour(self.node, avoid_node=waited_node)
        if target is not None:
            self.model.traffic.acquire(self, target)
            self.model.record_event("backoff", self, self.node, f"to {target}")
            yield from self._traverse(self.node, target, self.task)
        return "backoff"

    def _lifted(self) -> Generator:
        """An operator carries this AGV to ``lift_to`` (reserved for it) to clear a jam."""
        target, self.lift_to = self.lift_to, None
        model = self.model
        model.traffic.acquire(self, target)  # reserved by the model; a no-op then
        model.record_event("lift", self, self.node, f"operator moves it to {target}")
        model.traffic.release(self, self.node)
        self.node = None
        yield model.env.timeout(LIFT_S)
        self.node = target

    def _step_aside(self, avoid_node: str | None = None, avoid_agv: str | None = None,
                    ahead_ok: bool = False) -> Generator:
        """Drive to a free neighbour (``Model.free_neighbour``); False if none or halted."""
        model = self.model
        target = model.free_neighbour(self.node, avoid_node=avoid_node, avoid_agv=avoid_agv, ahead_ok=ahead_ok)
        if target is None:
            return False
        model.traffic.acquire(self, target)
        model.record_event("move_aside", self, self.node, f"to {target}" + (f" for {avoid_agv}" if avoid_agv else ""))
        ok = yield from self._traverse(self.node, target, self.task)
        return ok

    def _traverse(self, u: str, v: str, task: Task | None) -> Generator:
        """L0.0: drive the arc u -> v (this AGV already holds both nodes); L0.1: report.

        The traversal's ``wait_s`` is all the waiting for nodes since the last one (also
        attempts that ended in a detour, a back-off or a dropped task)."""
        model = self.model
        env = model.env
        wait_s, self.unreported_wait_s = self.unreported_wait_s, 0.0
        length_cm, surface = model.arc_data[u, v]
        start = env.now
        drive = model.physics.drive(self.vehicle, length_cm, surface, model.noise,
                                    load=self.payload if self.carrying else 0.0)
        yield env.timeout(drive.duration_s)
        self.wait_s += wait_s
        if not drive.completed:
            model.record_traversal(self, u, v, start, drive, math.nan, wait_s, task, False)
            self._halt(u, v)
            return False
        model.traffic.release(self, u)
        self.node = v
        self.traversals += 1
        self.reported_soc = drive.soc_end
        model.stuck.pop(self.agv_id, None)  # it moved: whatever held it has cleared
        self.replans = 0
        # L0.1 report: the arc, the observed time, the battery -- never the true cost
        predicted_s = model.coordinator.report(self, u, v, drive.duration_s, drive.soc_start)
        model.record_traversal(self, u, v, start, drive, predicted_s, wait_s, task, True)
        return True

    def _halt(self, u: str, v: str) -> None:
        self.state = HALTED
        self.model.record_event("halt", self, f"{u}->{v}", f"battery empty, soc={self.vehicle.battery.soc:.4f}")
        task, self.task = self.task, None
        self.model.coordinator.agv_halted(self, task)
        self.model.env.process(self._tow(u, v))

    def _tow(self, u: str, v: str) -> Generator:
        yield self.model.env.timeout(TOW_S)
        self.model.traffic.release(self, u)
        self.model.traffic.release(self, v)
        self.node = None
        self.model.record_event("towed", self, f"{u}->{v}", "off the floor")


class Coordinator(mesa.Agent):
    """The L1 controller: receives AGV reports, estimates costs, assigns, re-assigns, plans.

    Parameters
    ----------
    config : CoordinatorConfig
        Policy, estimator (and its parameters), re-assignment margin, charging threshold.
    characterisation : dict
        One-time measured traversal time (s) per arc at full battery (the "static" costs).
    """

    def __init__(self, model: "FleetModel", config: "CoordinatorConfig", characterisation: dict):
        super().__init__(model)
        self.config = config
        self.costs = CostModel(model.floor, config.policy, config.estimator, dict(config.estimator_params),
                               characterisation)
        self.planner = Planner(model.floor, self.costs)
        self.pending: list[Task] = []  # released, not yet assigned, in release order
        self._pinned_pending = 0  # how many of them are pinned to an AGV
        self.idle: dict[str, AGV] = {}
        self.unloaded: dict[str, Task] = {}  # assigned, not yet loaded (re-assignable)
        # the same by pickup node, and a lazy max-heap of their believed completion instants:
        # an idle AGV looks only at pickups it can reach in time, never at the whole fleet
        self._unloaded_at: dict[str, dict[str, Task]] = {}
        self._unloaded_ends: list[tuple[float, int, Task]] = []
        self._pushes = 0
        self.reassign_state = ReassignState()
        self.charger_holder: dict[str, str] = {}
        self.charge_waiters: dict[str, AGV] = {}
        self.reassignments = 0
        self._factor_at_check: dict[str, float] = {}
        self._checked_s: dict[str, float] = {}  # task -> last report-triggered re-check
        self.has_chargers = bool(model.floor.chargers)
        # node position -> an idle AGV may stand there: set whenever one arrives or turns idle,
        # cleared lazily when a look finds none, so that candidates are found by a search near
        # the pickup without going through the idle set
        self._idle_mark = np.zeros(len(self.planner.node_index), dtype=bool)
        # a lazy min-heap of (condition factor, push, agv_id) of idle AGVs: the lowest factor
        # among them bounds what an idle AGV outside a search radius could offer
        self._idle_factors: list[tuple[float, int, str]] = []
        self._idle_pushed: dict[str, float] = {}  # agv -> the factor of its entry in the heap

    # ---------------------------------------------------------------- L0.1 in
    def report(self, agv: AGV, u: str, v: str, observed_s: float, soc_start: float) -> float:
        """An AGV's L0.1 report after an arc (observed time, SoC at its start);
        returns the prediction the L1 had for that traversal."""
        predicted = self.costs.observe(agv.agv_id, u, v, observed_s, soc_start)
        if agv.agv_id in self.idle:  # parking or stepping aside
            self._idle_mark[self.planner.node_index[v]] = True
            self._note_idle_factor(agv.agv_id)
        task = agv.task
        if task is not None and self.idle and task.task_id in self.unloaded:
            # re-check only on news: the AGV's condition moved by half the margin since
            # the last check, and not more often than every RECHECK_EVERY_S per task
            factor = self.costs.factor(agv.agv_id)
            last = self._factor_at_check.get(agv.agv_id, 1.0)
            now = self.model.env.now
            if abs(factor - last) > 0.5 * self.config.reassign_margin * last and \
                    now - self._checked_s.get(task.task_id, -math.inf) >= RECHECK_EVERY_S:
                self._factor_at_check[agv.agv_id] = factor
                self._checked_s[task.task_id] = now
                self._recheck(task, agv)
        return predicted

    # -------------------------------------------------------------- tasks
    def release(self, task: Task, dispatch: bool = True) -> None:
        self.model.ports[task.pickup].release(task)
        self._add_pending(task)
        if dispatch:
            self.dispatch()

    def available(self, agv: AGV) -> bool:
        return agv.state == IDLE and agv.task is None and not (self.has_chargers and self.needs_charge(agv))

    def dispatch(self) -> None:
        """Assign pending tasks to idle AGVs (pinned ones to their AGV), oldest first.

        Costs what it assigns, not the backlog: pinned tasks are looked at only while
        some are pending, and the unpinned ones stop at the first that finds no idle AGV.
        """
        if not self.pending:
            return
        now = self.model.env.now
        gone: set[Task] = set()  # assigned here (failed ones leave ``pending`` by ``withdraw``)
        if self._pinned_pending:
            for task in list(self.pending):  # a copy: a failed task leaves the list
                if task.pinned_agv is None:
                    continue
                agv = self.model.agvs[task.pinned_agv]
                if agv.state == HALTED:
                    self.model.fail_task(task, f"pinned AGV {agv.agv_id} halted")
                elif agv.agv_id in self.idle and self.available(agv):
                    cost = self.planner.completion_s(agv.agv_id, agv.node, task.pickup, task.dropoff, 0.0,
                                                     self.config.load_s, self.config.unload_s)
                    self._assign(task, agv, Decision(agv.agv_id, cost, None, None), "assign", None)
                    gone.add(task)
        if self.idle and len(self.pending) > len(gone):  # an unpinned task needs an idle AGV
            if self.config.batch:
                gone |= self._dispatch_batch([t for t in self.pending if t.pinned_agv is None])
            else:
                for task in self.pending:
                    if task.pinned_agv is not None:
                        continue
                    candidates = self._candidates_near(task)
                    if not candidates:  # no idle AGV is available: the rest waits too
                        break
                    decision = self.planner.choose(task.pickup, task.dropoff, candidates,
                                                   self.config.load_s, self.config.unload_s)
                    if decision.agv_id is None:  # no idle AGV can reach this pickup (yet)
                        continue
                    self._assign(task, self.model.agvs[decision.agv_id], decision, "assign", None)
                    gone.add(task)
        if gone:
            self.pending = [t for t in self.pending if t not in gone]
            self._pinned_pending -= sum(1 for t in gone if t.pinned_agv is not None)
        if self.pending:
            self.model.check_starvation(now)

    def _dispatch_batch(self, unpinned: list[Task]) -> set[Task]:
        """Assign ``unpinned`` jointly over the available idle AGVs; returns those assigned."""
        candidates = self._all_available()
        if not unpinned or not candidates:
            return set()
        pairs = self.planner.assign_batch([(t.task_id, t.pickup, t.dropoff) for t in unpinned], candidates,
                                          self.config.load_s, self.config.unload_s)
        by_id = {t.task_id: t for t in unpinned}
        assigned = set()
        for task_id, decision in pairs:
            if decision.agv_id is not None:
                task = by_id[task_id]
                self._assign(task, self.model.agvs[decision.agv_id], decision, "assign", None)
                assigned.add(task)
        return assigned

    def _add_pending(self, task: Task) -> None:
        """Queue a released or returned task, kept in release order."""
        if self.pending and (self.pending[-1].release_s, self.pending[-1].task_id) > (task.release_s, task.task_id):
            bisect.insort(self.pending, task, key=lambda t: (t.release_s, t.task_id))
        else:
            self.pending.append(task)
        if task.pinned_agv is not None:
            self._pinned_pending += 1

    def withdraw(self, task: Task) -> None:
        """Take a task out of the queue (it failed while pending); no-op if not queued."""
        if task in self.pending:
            self.pending.remove(task)
            if task.pinned_agv is not None:
                self._pinned_pending -= 1

    def _assign(self, task: Task, agv: AGV, decision: Decision, kind: str, previous: AGV | None) -> None:
        now = self.model.env.now
        task.agv_id = agv.agv_id
        task.status = "assigned"
        if task.assigned_s is None:
            task.assigned_s = now
        task.cost_s = decision.cost_s
        task.decided_s = now
        agv.task = task
        self.idle.pop(agv.agv_id, None)
        if task.pinned_agv is None:
            self.unloaded[task.task_id] = task
            self._unloaded_at.setdefault(task.pickup, {})[task.task_id] = task
            self._pushes += 1
            heapq.heappush(self._unloaded_ends, (-(task.cost_s + now), self._pushes, task))
            if kind == "assign":
                holders = self.reassign_state.holders.get(task.task_id)
                if holders is not None and holders[-1] != agv.agv_id:
                    holders.append(agv.agv_id)  # a task back from a halted AGV: never hand it back there
        self._factor_at_check[agv.agv_id] = self.costs.factor(agv.agv_id)
        self.model.record_assignment(now, task, agv.agv_id, previous.agv_id if previous else None, kind, decision)
        agv.wake("assign")

    def _recheck(self, task: Task, current: AGV, candidates: list[AGV] | None = None) -> None:
        """Re-assign ``task`` if a candidate's estimated completion beats the current AGV's.

        ``candidates=None``: the idle AGVs among which ``choose`` decides as among all
        (``_candidates_near``), found by a search near the pickup, not over the fleet.
        """
        if current.node is None:
            return
        cfg = self.config
        if candidates is None:
            cands = self._candidates_near(task)
        else:
            cands = [Candidate(a.agv_id, a.node) for a in candidates if self.available(a)]
        if not cands:
            return
        # only a candidate beating the holder by the margin matters: bounded by the holder's
        # time along its base routes, choose() rules most re-checks out before any search
        upper = self.planner.completion_upper_s(current.agv_id, current.node, task.pickup, task.dropoff, 0.0,
                                                cfg.load_s, cfg.unload_s)
        best = self.planner.choose(task.pickup, task.dropoff, cands, cfg.load_s, cfg.unload_s,
                                   beat_s=(1.0 - cfg.reassign_margin) * upper)
        now = self.model.env.now
        if best.agv_id is None:  # no switch: note the task as reassign_choice would
            self.reassign_state.record_assign(task.task_id, current.agv_id, now)
            return
        current_cost = self.planner.completion_s(current.agv_id, current.node, task.pickup, task.dropoff, 0.0,
                                                 cfg.load_s, cfg.unload_s)
        switch_to = reassign_choice(task.task_id, (current.agv_id, current_cost), best, cfg.reassign_margin,
                                    self.reassign_state, task.loaded, task.pinned_agv is not None, now)
        if switch_to is None:
            return
        new = self.model.agvs[switch_to]
        new_cost = best.cost_s if best.agv_id == switch_to else best.runner_up_cost_s
        decision = Decision(switch_to, new_cost, current.agv_id, current_cost)
        current.task = None  # the displaced AGV stops at its next node and becomes free
        current.interrupt_wait(("drop", None))
        self.reassignments += 1
        self._assign(task, new, decision, "reassign", current)

    def _candidates_near(self, task: Task) -> list[Candidate]:
        """The idle AGVs among which ``Planner.choose`` finds the same decision as among all.

        ``choose`` re-costs exactly the ``k`` best by estimate (factor x base time to the
        pickup + the leg), so only those, and any tied with the k-th, are needed. The
        nodes are gone through nearest first (the pickup's cached base tree, sorted);
        only nodes where an idle AGV may stand (``_idle_mark``) are looked at, and the
        walk stops at the first node from which no AGV could beat the k-th best (it would
        need at least the idle AGVs' lowest factor x (its time + leg)). A small idle set is
        taken whole (same answer).
        """
        want = max(self.planner.refine, 2)
        if len(self.idle) <= 4 * want:
            return self._all_available()
        if task.leg_base_s is None:
            task.leg_base_s = self.planner.base_leg(task.pickup, task.dropoff)
        ranked = self.planner.nodes_by_base_time_to(task.pickup)
        if ranked is None:  # the tree cache is full of other targets
            return self._candidates_within_radius(task, want)
        order, times = ranked
        leg = task.leg_base_s
        f_min = self._idle_min_factor()
        mark = self._idle_mark
        factor = self.costs.factor
        best: list[float] = []  # the want lowest estimates so far, negated (a max-heap)
        found: list[tuple[float, AGV]] = []

        def beyond(time_s: float) -> bool:  # nobody from here on can tie the k-th best, let alone beat it
            return len(best) == want and f_min * (time_s + leg) > -best[0] * (1.0 + 1e-9) + 1e-9

        pos, chunk, done = 0, 64, False
        while pos < len(order) and not done and not beyond(float(times[pos])):
            block = order[pos:pos + chunk]
            hits = np.flatnonzero(mark[block])
            for h, time_s in zip(hits.tolist(), times[pos + hits].tolist()):
                if beyond(time_s):
                    done = True
                    break
                agv = self._available_idle_at(int(block[h]))
                if agv is None:
                    continue
                estimate = factor(agv.agv_id) * (time_s + leg)
                found.append((estimate, agv))
                if len(best) < want:
                    heapq.heappush(best, -estimate)
                elif estimate < -best[0]:
                    heapq.heapreplace(best, -estimate)
            pos += chunk
            chunk *= 2
        if len(best) < want:
            return [Candidate(a.agv_id, a.node) for _, a in found]
        kth = -best[0] * (1.0 + 1e-9) + 1e-9  # with those within rounding of it: choose() breaks ties
        return [Candidate(a.agv_id, a.node) for e, a in found if e <= kth]

    def _available_idle_at(self, k: int) -> AGV | None:
        """The available idle AGV standing on node position ``k`` (marked), if any; the mark
        is cleared when no idle AGV stands there any more."""
        name = self.planner.costs.nodes[k]
        agv = self.model.traffic.holder.get(name)
        if agv is None or agv.node != name or self.idle.get(agv.agv_id) is not agv:
            self._idle_mark[k] = False
            return None
        return agv if self.available(agv) else None

    def _candidates_within_radius(self, task: Task, want: int) -> list[Candidate]:
        """``_candidates_near`` without a cached tree: a reversed base search from the pickup
        that widens until the k-th best found beats what any AGV outside could reach."""
        leg = task.leg_base_s
        f_min = self._idle_min_factor()
        radius = self.planner.reach_s
        index, mark = self.planner.node_index, self._idle_mark
        while math.isfinite(radius):
            reach = self.planner.base_to(task.pickup, limit_s=radius)
            reached = np.flatnonzero(np.isfinite(reach))
            marked = reached[mark[reached]]
            if len(marked) >= len(self.idle):
                break
            found = []
            for k in marked.tolist():
                agv = self._available_idle_at(k)
                if agv is not None:
                    found.append(agv)
            if len(found) >= want:
                kth = heapq.nsmallest(want, (self.costs.factor(a.agv_id) * (reach[index[a.node]] + leg)
                                             for a in found))[-1]
                if kth < f_min * (radius + leg):
                    return [Candidate(a.agv_id, a.node) for a in found]
                # a wider search can only lower the k-th best: this radius is enough
                radius = max(radius, (kth / f_min - leg) * (1.0 + 1e-9) + 1e-9)
            else:
                radius = radius * 4.0 if radius < 1e7 else math.inf
        return self._all_available()

    def _note_idle_factor(self, agv_id: str) -> None:
        """Enter an idle AGV's factor in the heap (on turning idle, and on each of its reports)."""
        factor = self.costs.factor(agv_id)
        if self._idle_pushed.get(agv_id) != factor:
            self._idle_pushed[agv_id] = factor
            self._pushes += 1
            heapq.heappush(self._idle_factors, (factor, self._pushes, agv_id))

    def _idle_min_factor(self) -> float:
        """The lowest condition factor among the idle AGVs (stale heap entries dropped)."""
        heap = self._idle_factors
        while heap:
            factor, _, agv_id = heap[0]
            if agv_id in self.idle and self.costs.factor(agv_id) == factor:
                return factor
            heapq.heappop(heap)
            if self._idle_pushed.get(agv_id) == factor:
                del self._idle_pushed[agv_id]
                if agv_id in self.idle:  # its factor moved without a report: enter the new one
                    self._note_idle_factor(agv_id)
        return self.costs.fleet_min_factor

    def _all_available(self) -> list[Candidate]:
        """Every available idle AGV as a candidate (``available`` inlined: this runs per decision)."""
        charging, below = self.has_chargers, self.config.charge_below
        return [Candidate(a.agv_id, a.node) for a in self.idle.values()
                if a.state == IDLE and a.task is None and not (charging and a.reported_soc < below)]

    def drop_unloaded(self, task: Task) -> None:
        """The task is no longer re-assignable (loading, loaded, returned or ended)."""
        if self.unloaded.pop(task.task_id, None) is not None:
            at = self._unloaded_at.get(task.pickup)
            if at is not None:
                at.pop(task.task_id, None)
                if not at:
                    del self._unloaded_at[task.pickup]

    def loading_started(self, agv: AGV, task: Task) -> None:
        self.drop_unloaded(task)  # from now on the task stays with this AGV

    def task_loaded(self, agv: AGV, task: Task) -> None:
        task.pickup_s = self.model.env.now
        task.status = "loaded"
        self.drop_unloaded(task)

    def task_completed(self, agv: AGV, task: Task) -> None:
        task.dropoff_s = self.model.env.now
        task.status = "completed"
        self.model.task_ended(task)

    def agv_idle(self, agv: AGV) -> None:
        """An AGV has nothing to do: give it work, or let it take over a slow AGV's task."""
        self.idle[agv.agv_id] = agv
        if agv.node is not None:
            self._idle_mark[self.planner.node_index[agv.node]] = True
        self._note_idle_factor(agv.agv_id)
        self.dispatch()
        if agv.task is not None or not self.unloaded or not self.available(agv):
            return
        # one search from the idle AGV bounds its completion of every re-assignable task;
        # only tasks it could win by more than the margin get an exact re-check.
        now = self.model.env.now
        handling = self.config.load_s + self.config.unload_s
        factor = self.costs.factor(agv.agv_id)
        keep = 1.0 - self.config.reassign_margin
        ends = self._unloaded_ends
        while ends and not (self.unloaded.get(ends[0][2].task_id) is ends[0][2]
                            and ends[0][2].cost_s + ends[0][2].decided_s == -ends[0][0]):
            heapq.heappop(ends)  # stale: loaded, ended, or re-decided since pushed
        if not ends:
            return
        latest = ends[0][2]
        horizon = latest.cost_s - (now - latest.decided_s)  # the longest believed remaining time
        if not horizon > handling:
            return
        limit_s = 1.5 * horizon / max(factor, 1e-6)
        promising = []
        times = self.planner.base_times_from(agv.node, list(self._unloaded_at))
        for (pickup, tasks), to_pickup in zip(self._unloaded_at.items(), times):
            if not to_pickup <= limit_s:
                continue
            for task in tasks.values():
                holder = self.model.agvs[task.agv_id]
                if holder is agv or holder.task is not task or holder.node is None:
                    continue
                if task.leg_base_s is None:
                    task.leg_base_s = self.planner.base_leg(task.pickup, task.dropoff)
                bound = factor * (to_pickup + task.leg_base_s) + handling
                remaining = task.cost_s - (now - task.decided_s)
                if bound < keep * remaining * TAKEOVER_SLACK:  # slack: the holder may be slower than believed
                    promising.append((bound / remaining, task.task_id, task, holder))
        # the exact re-check costs planner searches: only the most promising few, so that
        # an AGV becoming idle costs the same in a fleet of 10 or of 1,000
        promising.sort(key=lambda item: item[:2])
        for _, _, task, holder in promising[:TAKEOVER_CHECKS]:
            self._recheck(task, holder, [agv])
            if agv.task is not None:
                break

    def agv_halted(self, agv: AGV, task: Task | None) -> None:
        self.idle.pop(agv.agv_id, None)
        self.charge_waiters.pop(agv.agv_id, None)
        if task is not None and not task.ended:
            self.drop_unloaded(task)
            # the operator returns a load that was on board to its pickup port
            task.status = "pending"
            task.agv_id = None
            task.pickup_s = None
            self.model.record_event("task_returned", agv, task.pickup, task.task_id)
            self.model.ports[task.pickup].release(task)
            self._add_pending(task)
        if agv.charger is not None:
            self.release_charger(agv, agv.charger)
        self.dispatch()
        self.model.check_starvation(self.model.env.now)

    # ------------------------------------------------------------- planning
    def plan(self, agv: AGV, src: str, dst: str, avoid: set[str]) -> list[str]:
        if avoid:
            try:
                return self.planner.path(agv.agv_id, src, dst, avoid=avoid)[1]
            except ValueError:
                pass
        return self.planner.path(agv.agv_id, src, dst)[1]

    def has_detour(self, agv: AGV, blocked: str) -> bool:
        """Is there a path to the AGV's goal that avoids ``blocked``?"""
        goal = self._goal(agv)
        if goal is None or goal == blocked:
            return False
        try:
            path = self.planner.path(agv.agv_id, agv.node, goal, avoid={blocked})[1]
        except ValueError:
            return False
        return blocked not in path

    def _goal(self, agv: AGV) -> str | None:
        if agv.state == TO_PICKUP and agv.task is not None:
            return agv.task.pickup
        if agv.state == TO_DROPOFF and agv.task is not None:
            return agv.task.dropoff
        if agv.state == TO_CHARGER:
            return agv.charger
        return None

    # ------------------------------------------------------------- charging
    def needs_charge(self, agv: AGV) -> bool:
        """Below ``charge_below`` by the AGV's last report (the L1 does not read batteries)."""
        return self.has_chargers and agv.reported_soc < self.config.charge_below

    def reserve_charger(self, agv: AGV) -> str | None:
        """The nearest free charger for ``agv`` (reserved), or None (then it waits for one)."""
        free = [c for c in self.model.floor.chargers if c not in self.charger_holder]
        best, best_cost = None, math.inf
        for charger in free:
            holder = self.model.traffic.holder.get(charger)
            if holder is not None and holder is not agv and holder.state != IDLE:
                continue
            try:
                cost = self.planner.path(agv.agv_id, agv.node, charger)[0]
            except ValueError:
                continue
            if cost < best_cost:
                best, best_cost = charger, cost
        if best is None:
            self.charge_waiters[agv.agv_id] = agv
            return None
        self.charge_waiters.pop(agv.agv_id, None)
        self.idle.pop(agv.agv_id, None)
        self.charger_holder[best] = agv.agv_id
        agv.charger = best
        return best

    def release_charger(self, agv: AGV, charger: str) -> None:
        self.charger_holder.pop(charger, None)
        agv.charger = None
        for waiter in list(self.charge_waiters.values()):
            waiter.wake("charger")  # each looks again; one wins the charger
