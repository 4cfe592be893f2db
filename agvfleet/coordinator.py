"""The L1 controller (the paper's PC level): reports in, estimates, assignment, re-assignment, chargers.

The coordinator knows the fleet only through the AGVs' reports
(:class:`agvfleet.domain.Report`): it keeps the last report of every AGV and commands
them through their links (:class:`agvfleet.agents.Link`). It never holds an AGV
object, so it cannot read a battery or the physics: its costs are what its
:class:`agvfleet.costs.CostModel` makes of the reports. The traffic rule
(:mod:`agvfleet.traffic`), the other half of the L1, says when an AGV may move.

What a report means to it (``Coordinator.report``):

* after an arc: the estimators learn the observed time; the AGV's task may be
  re-checked (a better AGV takes it over);
* ``idle`` (with a node): the AGV asks for work -- a charger when its reported SoC is
  below ``charge_below``, else a task (``dispatch``), or it takes over a task another
  AGV is slow to reach;
* a change of state: ``loading`` (the task stays with it), ``loading -> to_dropoff``
  (loaded), ``unloading -> idle`` (delivered), ``halted`` (its task goes back to the
  queue), ``charging -> idle`` (charged: its condition factor restarts), ``broken`` (a
  fault: its task goes back to the queue; ``broken -> idle`` when repaired);
* a refused arc or a charger that gave no current: believed out of service for a retry
  time that doubles (:mod:`agvfleet.closures`).

Its parts: the candidates near a task (:mod:`agvfleet.candidates`), who gets a pending task
(:mod:`agvfleet.dispatch`), re-assignment and its
re-check triggers (:mod:`agvfleet.reassignment`), the range check and the chargers
(:mod:`agvfleet.charging`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import mesa

from agvfleet.assignment import Decision, Planner
from agvfleet.candidates import IdleCandidates
from agvfleet.clearing import PortClearing
from agvfleet.charging import ChargerDispatch
from agvfleet.range_check import RangeGuard
from agvfleet.closures import Refusals
from agvfleet.dispatch import Dispatcher, PortGate
from agvfleet.traffic.admission import AssignedTasks
from agvfleet.costs import CostModel
from agvfleet.domain import AgvState, AssignKind, Report, Task, TaskStatus
from agvfleet.dwell import DwellPoints
from agvfleet.energy import EnergyModel
from agvfleet.pending import PendingTasks
from agvfleet.reassignment import Reassigner

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.model import FleetModel
    from agvfleet.scenario import CoordinatorConfig

IDLE, LOADING, TO_DROPOFF, UNLOADING = AgvState.IDLE, AgvState.LOADING, AgvState.TO_DROPOFF, AgvState.UNLOADING
TO_CHARGER, CHARGING, HALTED = AgvState.TO_CHARGER, AgvState.CHARGING, AgvState.HALTED
BROKEN = AgvState.BROKEN

#: Until an AGV has reported, the charge of an arc is believed this many times its reference
#: (the characterised time at nominal draw, measured at full charge): over the battery's
#: plateau an AGV drives slower than fresh off the charger, so an arc takes more charge
#: (about 1.6x for the paper robot). Erring high sends an AGV to charge rather than into a
#: halt; a few reports replace the prior.
ENERGY_PRIOR_FACTOR = 1.5


class Coordinator(mesa.Agent):
    """The L1 controller: receives AGV reports, estimates costs, assigns, re-assigns, plans.

    It keeps, per AGV, its last :class:`~agvfleet.domain.Report` (``reports``), the task
    it gave it (``assigned``) and the link to command it (``links``); an "AGV" handed
    around inside is its last report. ``candidates``, ``reassign`` and ``chargers`` are its
    parts (module docstring).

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
                               characterisation, fleet_prior=config.fleet_prior)
        self.planner = Planner(model.floor, self.costs)
        # the charge of each arc, learned per (AGV, arc) from the reported SoC (agvfleet.energy)
        self.energy = EnergyModel(model.floor, characterisation, config.estimator, dict(config.estimator_params),
                                  per_arc=config.policy == "estimated")
        self.range = RangeGuard(self)
        self.chargers = ChargerDispatch(self)
        self._prior: dict[str, float] = {}  # agv -> the time condition factor of its type before reports
        self._reference_type = model.scenario.vehicle_type(model.scenario.reference_type)
        self.pending = PendingTasks()  # released, not yet assigned, in release order
        self.reports: dict[str, Report] = {}  # agv -> its last report
        self.assigned = AssignedTasks()  # agv -> the task it serves (and the ports they are bound for)
        self.links: dict[str, Any] = {}  # agv -> its command link
        self.idle: dict[str, Report] = {}  # agvs waiting for work -> their last report
        self.reassign = Reassigner(self)
        self.has_chargers = bool(model.floor.chargers)
        self.refusals = Refusals(model.env, self.costs, lambda kind, where, detail:
                                 model.record_event(kind, None, where, detail), self.chargers.chargers_back,
                                 lambda: (model.traffic_rule.arcs_reopened(), self.dispatch()))
        self.candidates = IdleCandidates(self)
        self.clearing = PortClearing(self)  # the waits for idle AGVs to clear dead-end ports
        self.dispatcher = Dispatcher(self)
        self.port_caps = PortGate(self)  # the caps per port (``port_cap``)
        self.dwell = DwellPoints(self)  # where idle AGVs wait (``dwell``)

    @property
    def reassignments(self) -> int:
        """How many tasks moved to another AGV so far."""
        return self.reassign.made

    @property
    def charge_sessions(self) -> list[tuple[str, str, float, float]]:
        """Every charger reservation: (agv, charger, queue wait s, reserved at s)."""
        return self.chargers.sessions

    @property
    def queue_wait_s(self) -> dict[str, float]:
        """Per AGV, how long it queued for its last charger (s)."""
        return self.chargers.queue_wait_s

    # ---------------------------------------------------------------- L0.1 in
    def register(self, link: Any, report: Report, vehicle_type: Any = None) -> None:
        """An AGV joins the fleet: its command link, first report (where it starts) and its
        datasheet (:class:`agvfleet.vehicles.VehicleType`; None: the fleet's reference type).
        A type faster than the reference is believed faster by the speed ratio until it reports."""
        self.links[report.agv_id] = link
        self.reports[report.agv_id] = report
        vtype = self._reference_type if vehicle_type is None else vehicle_type
        prior = self._reference_type.max_speed_cm_s / vtype.max_speed_cm_s
        if prior != 1.0:
            self._prior[report.agv_id] = prior
        self.costs.register(report.agv_id, prior, vtype.name)
        self.costs.note_soc(report.agv_id, report.soc)
        self.energy.register(report.agv_id, vtype, prior * ENERGY_PRIOR_FACTOR)
        self.chargers.register(report.agv_id, vtype.charge_c_rate)

    def report(self, r: Report) -> float | None:
        """Take one L0.1 report; after an arc, return the prediction the L1 had for it (s)."""
        agv_id = r.agv_id
        prev = self.reports[agv_id]
        self.reports[agv_id] = r
        self.costs.note_soc(agv_id, r.soc)
        if agv_id in self.idle:
            self.idle[agv_id] = r
        if r.heading is not None:  # an idle AGV under way: a candidate at the arc's end (IdleCandidates)
            self.candidates.set_off(r)
            return None
        if r.arc is not None:
            return self._traversed(r)
        if r.refused_arc is not None:
            self.refusals.arc_refused(*r.refused_arc)
            self.dispatcher.give_back_cut_off()
            return None
        if r.failed_charger is not None:
            self.refusals.charger_failed(r.failed_charger)
        if prev.state != r.state:
            self._state_changed(r, prev)
        if r.state == IDLE:
            if r.node is None:  # an operator carries it: no work meanwhile
                self.idle.pop(agv_id, None)
            else:
                self._ready(r)
        return None

    def _state_changed(self, r: Report, prev: Report) -> None:
        """What a change of state means (module docstring)."""
        agv_id, state, chargers = r.agv_id, r.state, self.chargers
        if state == LOADING:
            self.drop_unloaded(self.assigned[agv_id])  # from now on the task stays with this AGV
        elif state == TO_DROPOFF and prev.state == LOADING:
            self.task_loaded(self.assigned[agv_id])
        elif state == HALTED:
            chargers.charge_first.discard(agv_id)
            self.agv_halted(r, self.assigned.pop(agv_id, None))
        elif state == BROKEN:
            chargers.charge_first.discard(agv_id)
            self.agv_broken(r, prev)
        elif state == CHARGING:
            chargers.charge_first.discard(agv_id)
            chargers.plugged(r)
        elif state == IDLE:
            if prev.state == UNLOADING:
                self.task_completed(self.assigned.pop(agv_id))
            elif prev.state == CHARGING:
                if r.failed_charger is None:
                    self.costs.recharged(agv_id, prev.soc, r.soc, self._prior.get(agv_id, 1.0))
                    if agv_id in chargers.of:
                        self.refusals.charger_worked(chargers.of[agv_id])
                chargers.release(agv_id)
            elif prev.state == TO_CHARGER:
                chargers.release(agv_id)

    def _ready(self, r: Report) -> None:
        """An idle AGV asks for work: a charger if it is low (or queued for one), else a task."""
        self.chargers.to_wake.discard(r.agv_id)
        if (self.chargers.needs_charge(r) or r.agv_id in self.chargers.waiters) and self.chargers.go_charge(r):
            return
        self.agv_idle(r)

    def _traversed(self, r: Report) -> float:
        """After an arc: learn its time; re-check the AGV's task on news."""
        u, v = r.arc
        predicted = self.costs.observe(r.agv_id, u, v, r.observed_s, r.soc_start, r.load)
        self.assigned.moved(r.agv_id, v)  # (a loaded AGV out of its pickup's dead-end zones frees them)
        self.refusals.arc_passed(u, v)
        if r.soc_start is not None:
            self.dispatcher.give_back_out_of_range(r, self.energy.observe(r.agv_id, u, v, r.soc_start, r.soc, r.load))
        if r.agv_id in self.idle:  # parking or stepping aside
            self.candidates.mark(v)
            self.candidates.note_factor(r.agv_id)
        self.reassign.after_arc(r)
        return predicted

    # -------------------------------------------------------------- tasks
    def release(self, task: Task, dispatch: bool = True) -> None:
        """A task is released at its pickup port: queue it (and assign what can be)."""
        self.model.ports[task.pickup].release(task)
        self.dwell.released(task)
        self.pending.add(task)
        if dispatch:
            self.dispatch()

    def available(self, agv: Report) -> bool:
        """The AGV is idle, without a task, and not due to charge: it can take one."""
        return agv.state == IDLE and agv.agv_id not in self.assigned and not (
            self.has_chargers and self.chargers.needs_charge(agv))

    def dispatch(self) -> None:
        """Assign pending tasks to idle AGVs (pinned ones to their AGV), oldest first.

        Costs what it assigns, not the backlog: pinned tasks are looked at only while
        some are pending, and the unpinned ones stop at the first that finds no idle AGV.
        """
        if not self.pending:
            return
        now = self.model.env.now
        gone: set[Task] = self.dispatcher.pinned(self.pending) if self.pending.pinned else set()
        admission = self.model.traffic_rule.admission  # (None: no cap on the AGVs at work)
        room = len(self.reports) if admission is None else admission.room(len(self.assigned))
        if self.idle and len(self.pending) > len(gone) and room > 0:  # an unpinned task needs an idle AGV
            if self.config.batch:
                gone |= self.dispatcher.batch([t for t in self.pending if t.pinned_agv is None], room)
            else:
                gone |= self.dispatcher.each(self.pending, room)
        if gone:
            self.pending.take_out(gone)
        if self.chargers.to_wake:
            self.chargers.wake_charge_first()
        if self.pending:
            self.chargers.unplug_due()
            self.model.check_starvation(now)

    def assign(self, task: Task, agv: Report, decision: Decision, kind: AssignKind, previous: Report | None) -> None:
        """Give ``task`` to ``agv`` (``kind``: ``assign`` or ``reassign``, from ``previous``) and command it."""
        now = self.model.env.now
        task.agv_id = agv.agv_id
        task.status = TaskStatus.ASSIGNED
        if task.assigned_s is None:
            task.assigned_s = now
        task.cost_s = decision.cost_s
        task.decided_s = now
        self.assigned[agv.agv_id] = task
        self.idle.pop(agv.agv_id, None)
        self.chargers.took_task(agv.agv_id)
        self.reassign.assigned(task, agv.agv_id, kind, now)
        self.model.record_assignment(now, task, agv.agv_id, previous.agv_id if previous else None, kind, decision)
        self.links[agv.agv_id].assign(task)

    def drop_unloaded(self, task: Task) -> None:
        """The task is no longer re-assignable (loading, loaded, returned or ended)."""
        self.reassign.drop(task)

    def task_loaded(self, task: Task) -> None:
        """The task's AGV has loaded it."""
        self.assigned.loaded(task, self.model.env.now)
        task.status = TaskStatus.LOADED
        self.drop_unloaded(task)
        if self.pending and self.port_caps.limits() is not None:
            self.dispatch()  # its pickup has one AGV less bound for it: a task may wait for that

    def task_completed(self, task: Task) -> None:
        """The task's AGV has unloaded it at the dropoff."""
        task.dropoff_s = self.model.env.now
        task.status = TaskStatus.COMPLETED
        self.model.task_ended(task)

    def agv_idle(self, agv: Report) -> None:
        """An AGV has nothing to do: give it work, let it take over a slow AGV's task, or send it to wait elsewhere."""
        new_spell = agv.agv_id not in self.idle and self.dwell.spell(agv.agv_id)
        self.idle[agv.agv_id] = agv
        if agv.node is not None:
            self.candidates.mark(agv.node)
        self.candidates.note_factor(agv.agv_id)
        self.dispatch()
        if agv.agv_id not in self.assigned and agv.agv_id in self.idle and self.chargers.charge_when_idle(agv):
            return
        if agv.agv_id in self.assigned or not self.available(agv):
            return
        self.reassign.take_over(agv)
        if agv.agv_id not in self.assigned:
            self.dwell.place(agv, new_spell)

    def agv_halted(self, agv: Report, task: Task | None) -> None:
        """A halt (or a fault): the AGV's task goes back to the queue, its charger is freed."""
        self.idle.pop(agv.agv_id, None)
        self.chargers.waiters.pop(agv.agv_id, None)
        if task is not None and not task.ended:
            self.drop_unloaded(task)
            # the operator returns a load that was on board to its pickup port
            task.status = TaskStatus.PENDING
            task.agv_id = None
            task.pickup_s = None
            self.model.record_event("task_returned", agv, task.pickup, task.task_id)
            self.model.ports[task.pickup].release(task)
            self.pending.add(task)
        if agv.agv_id in self.chargers.of:
            self.chargers.release(agv.agv_id)
        self.dispatch()
        self.model.check_starvation(self.model.env.now)

    def agv_broken(self, agv: Report, prev: Report) -> None:
        """A fault report: the AGV's task goes back to the queue (a load on board to its pickup)."""
        task = self.assigned.pop(agv.agv_id, None)
        if task is not None and prev.state == UNLOADING:
            self.task_completed(task)  # it had unloaded before the fault
            task = None
        elif prev.state == CHARGING:
            self.costs.reset_condition(agv.agv_id)
        self.agv_halted(agv, task)

    # ------------------------------------------------------------- planning
    def plan(self, agv_id: str, src: str, dst: str, avoid: set[str]) -> list[str]:
        """The route (nodes) ``src -> dst`` for this AGV on its believed costs, around
        ``avoid`` when there is a way."""
        if avoid:
            try:
                return self.planner.path(agv_id, src, dst, avoid=avoid)[1]
            except ValueError:
                pass
        return self.planner.path(agv_id, src, dst)[1]
