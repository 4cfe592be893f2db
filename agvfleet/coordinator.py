"""The L1 controller (the paper's PC level): reports in, estimates, assignment, re-assignment, chargers.

The coordinator knows the fleet only through the AGVs' reports
(:class:`agvfleet.domain.Report`): it keeps the last report of every AGV and commands
them through their links (:class:`agvfleet.agents.Link`). It never holds an AGV
object, so it cannot read a battery or the physics: its costs are what its
:class:`agvfleet.planning.CostModel` makes of the reports. The traffic rule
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
"""

from __future__ import annotations

import bisect
import heapq
import math
from typing import TYPE_CHECKING, Any

import mesa
import numpy as np

from agvfleet.charging import RangeGuard
from agvfleet.closures import Refusals
from agvfleet.domain import AgvState, Report, Task, TaskStatus
from agvfleet.energy import EnergyModel
from agvfleet.planning import Candidate, CostModel, Decision, Planner, ReassignState, reassign_choice

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.model import FleetModel
    from agvfleet.scenario import CoordinatorConfig

IDLE, LOADING, TO_DROPOFF, UNLOADING = AgvState.IDLE, AgvState.LOADING, AgvState.TO_DROPOFF, AgvState.UNLOADING
TO_CHARGER, CHARGING, HALTED = AgvState.TO_CHARGER, AgvState.CHARGING, AgvState.HALTED
BROKEN = AgvState.BROKEN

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
#: Confidence-aware re-assignment: a task moves only when the other AGV is better by the
#: margin plus ``confidence_z`` standard deviations of the two AGVs' cost beliefs (the log-variance
#: of their condition factors added). A factor learned from one or two reports is a noisy
#: guess (5-10 %): without this, ``estimated`` moved tasks on such guesses and its lead times
#: were ~3 % longer than ``euclidean``'s on the RMF floors (benchmarks/leadtime_ratio.py).
#: (``coordinator.confidence_z``, default 0: off -- it also delays the paper's AGV#6 / AGV#7
#: swap, which is decided on the first report of a drained AGV).
#: ... and the margin never exceeds this.
MAX_MARGIN = 0.9
#: A dispatch stops after this many tasks whose only candidates failed the range check (they
#: wait for an AGV with more charge, or a charged one): a long backlog is not gone through
#: for every AGV that turns idle low.
RANGE_FAILED_TASKS = 8
#: Until an AGV has reported, the charge of an arc is believed this many times its reference
#: (the characterised time at nominal draw, measured at full charge): over the battery's
#: plateau an AGV drives slower than fresh off the charger, so an arc takes more charge
#: (about 1.6x for the paper robot). Erring high sends an AGV to charge rather than into a
#: halt; a few reports replace the prior.
ENERGY_PRIOR_FACTOR = 1.5




class Coordinator(mesa.Agent):
    """The L1 controller: receives AGV reports, estimates costs, assigns, re-assigns, plans.

    It keeps, per AGV, its last :class:`~agvfleet.domain.Report` (``reports``), the task
    it gave it (``assigned``) and the link to command it; an "AGV" handed around inside is
    its last report.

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
        # the charge of each arc, learned per (AGV, arc) from the reported SoC (agvfleet.energy)
        self.energy = EnergyModel(model.floor, characterisation, config.estimator, dict(config.estimator_params),
                                  per_arc=config.policy == "estimated")
        self.range = RangeGuard(self)
        self.charge_first: set[str] = set()  # AGVs that failed a range check a charge would fix
        self.to_wake: set[str] = set()  # ... marked since the last dispatch: woken once
        self.charge_target: dict[str, float] = {}  # ... the SoC their charge-first detour stops at
        self._prior: dict[str, float] = {}  # agv -> the time condition factor of its type before reports
        self._reference_type = model.scenario.vehicle_type(model.scenario.reference_type)
        self._queued_s: dict[str, float] = {}  # agv -> when it joined the charger queue
        self.charge_sessions: list[tuple[str, str, float, float]] = []  # agv, charger, queue wait s, reserved at s
        self.queue_wait_s: dict[str, float] = {}  # agv -> how long it queued for its last charger
        self.stranded = 0  # AGVs not sent to a charger they could not reach (``stranded`` events)
        self.pending: list[Task] = []  # released, not yet assigned, in release order
        self._pinned_pending = 0  # how many of them are pinned to an AGV
        self.reports: dict[str, Report] = {}  # agv -> its last report
        self.assigned: dict[str, Task] = {}  # agv -> the task it serves
        self._links: dict[str, Any] = {}  # agv -> its command link
        self._tasks: dict[str, Task] = {}  # every released task, by id
        self.idle: dict[str, Report] = {}  # agvs waiting for work -> their last report
        self.unloaded: dict[str, Task] = {}  # assigned, not yet loaded (re-assignable)
        # the same by pickup node, and a lazy max-heap of their believed completion instants:
        # an idle AGV looks only at pickups it can reach in time, never at the whole fleet
        self._unloaded_at: dict[str, dict[str, Task]] = {}
        self._unloaded_ends: list[tuple[float, int, Task]] = []
        self._pushes = 0
        self.reassign_state = ReassignState()
        self.charger_holder: dict[str, str] = {}  # charger -> the agv it is reserved for
        self.charger_of: dict[str, str] = {}  # agv -> its reserved charger
        self.charge_waiters: dict[str, Report] = {}
        self.reassignments = 0
        self._factor_at_check: dict[str, float] = {}
        self._checked_s: dict[str, float] = {}  # task -> last report-triggered re-check
        self.has_chargers = bool(model.floor.chargers)
        self.refusals = Refusals(model.env, self.costs, lambda kind, where, detail:
                                 model.record_event(kind, None, where, detail), self._chargers_back)
        # node position -> an idle AGV may stand there: set whenever one arrives or turns idle,
        # cleared lazily when a look finds none, so that candidates are found by a search near
        # the pickup without going through the idle set
        self._idle_mark = np.zeros(len(self.planner.node_index), dtype=bool)
        # a lazy min-heap of (condition factor, push, agv_id) of idle AGVs: the lowest factor
        # among them bounds what an idle AGV outside a search radius could offer
        self._idle_factors: list[tuple[float, int, str]] = []
        self._idle_pushed: dict[str, float] = {}  # agv -> the factor of its entry in the heap

    # ---------------------------------------------------------------- L0.1 in
    def register(self, link: Any, report: Report, vehicle_type: Any = None) -> None:
        """An AGV joins the fleet: its command link, first report (where it starts) and its
        datasheet (:class:`agvfleet.vehicles.VehicleType`; None: the fleet's reference type).
        A type faster than the reference is believed faster by the speed ratio until it reports."""
        self._links[report.agv_id] = link
        self.reports[report.agv_id] = report
        vtype = self._reference_type if vehicle_type is None else vehicle_type
        prior = self._reference_type.max_speed_cm_s / vtype.max_speed_cm_s
        if prior != 1.0:
            self._prior[report.agv_id] = prior
            self.costs.reset_condition(report.agv_id, prior)
        self.energy.register(report.agv_id, vtype, prior * ENERGY_PRIOR_FACTOR)

    def report(self, r: Report) -> float | None:
        """Take one L0.1 report; after an arc, return the prediction the L1 had for it (s)."""
        agv_id = r.agv_id
        prev = self.reports[agv_id]
        self.reports[agv_id] = r
        if agv_id in self.idle:
            self.idle[agv_id] = r
        if r.arc is not None:
            return self._traversed(r)
        if r.refused_arc is not None:
            self.refusals.arc_refused(*r.refused_arc)
            return None
        if r.failed_charger is not None:
            self.refusals.charger_failed(r.failed_charger)
        state = r.state
        if prev.state != state:
            if state == LOADING:
                self.drop_unloaded(self.assigned[agv_id])  # from now on the task stays with this AGV
            elif state == TO_DROPOFF and prev.state == LOADING:
                self.task_loaded(self.assigned[agv_id])
            elif state == HALTED:
                self.charge_first.discard(agv_id)
                self.agv_halted(r, self.assigned.pop(agv_id, None))
            elif state == BROKEN:
                self.charge_first.discard(agv_id)
                self.agv_broken(r, prev)
            elif state == CHARGING:
                self.charge_first.discard(agv_id)
            elif state == IDLE:
                if prev.state == UNLOADING:
                    self.task_completed(self.assigned.pop(agv_id))
                elif prev.state == CHARGING:
                    if r.failed_charger is None:
                        self.costs.reset_condition(agv_id, self._prior.get(agv_id, 1.0))  # its old slowness is gone
                        if agv_id in self.charger_of:
                            self.refusals.charger_worked(self.charger_of[agv_id])
                    self.release_charger(agv_id)
                elif prev.state == TO_CHARGER:
                    self.release_charger(agv_id)
        if state == IDLE:
            if r.node is None:  # an operator carries it: no work meanwhile
                self.idle.pop(agv_id, None)
            else:
                self._ready(r)
        return None

    def _ready(self, r: Report) -> None:
        """An idle AGV asks for work: a charger if it is low (or queued for one), else a task."""
        self.to_wake.discard(r.agv_id)
        if (self.needs_charge(r) or r.agv_id in self.charge_waiters) and self._go_charge(r):
            return
        self.agv_idle(r)

    def _go_charge(self, r: Report) -> bool:
        """Send ``r`` to a charger (True), or queue it for one; an AGV that cannot reach any
        charger on its predicted charge is not sent (``stranded``)."""
        if not self.range.can_reach_charger(r):
            if r.agv_id not in self._queued_s:
                self._queued_s[r.agv_id] = math.inf  # noted once
                self.stranded += 1
                self.model.record_event("stranded", None, r.node,
                                        f"{r.agv_id}: soc {r.soc:.4f} cannot reach a charger; not sent")
            return False
        charger = self.reserve_charger(r)
        if charger is not None:
            target = self.charge_target.pop(r.agv_id, None)
            stop_at = target if target is not None and r.soc >= self.config.charge_below else self.config.charge_to
            self._links[r.agv_id].send_to_charger(charger, stop_at)
            return True
        self._links[r.agv_id].wait_for_charger()
        return False

    def _traversed(self, r: Report) -> float:
        """After an arc: learn its time; re-check the AGV's task on news."""
        agv = r
        u, v = r.arc
        predicted = self.costs.observe(agv.agv_id, u, v, r.observed_s, r.soc_start)
        self.refusals.arc_passed(u, v)
        if r.soc_start is not None:
            self.energy.observe(agv.agv_id, u, v, r.soc_start, r.soc)
        if agv.agv_id in self.idle:  # parking or stepping aside
            self._idle_mark[self.planner.node_index[v]] = True
            self._note_idle_factor(agv.agv_id)
        task = self.assigned.get(agv.agv_id)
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
        self._tasks[task.task_id] = task
        self.model.ports[task.pickup].release(task)
        self._add_pending(task)
        if dispatch:
            self.dispatch()

    def available(self, agv: Report) -> bool:
        return agv.state == IDLE and agv.agv_id not in self.assigned and not (self.has_chargers and self.needs_charge(agv))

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
                agv = self.reports[task.pinned_agv]
                if agv.state == HALTED:
                    self.model.fail_task(task, f"pinned AGV {agv.agv_id} halted")
                elif agv.agv_id in self.idle and self.available(agv) and \
                        self.range.fits(agv, task.pickup, task.dropoff, task.task_id):
                    cost = self.planner.completion_s(agv.agv_id, agv.node, task.pickup, task.dropoff, 0.0,
                                                     self.config.load_s, self.config.unload_s)
                    self._assign(task, agv, Decision(agv.agv_id, cost, None, None), "assign", None)
                    gone.add(task)
        if self.idle and len(self.pending) > len(gone):  # an unpinned task needs an idle AGV
            if self.config.batch:
                gone |= self._dispatch_batch([t for t in self.pending if t.pinned_agv is None])
            else:
                out_of_range = 0
                for task in self.pending:
                    if task.pinned_agv is not None:
                        continue
                    candidates = self._candidates_near(task)
                    if not candidates:  # no idle AGV is available: the rest waits too
                        break
                    decision = self._choose_in_range(task, candidates)
                    if decision.agv_id is None:  # no idle AGV can reach this pickup (yet), or in range
                        if decision.runner_up_agv_id == "range":
                            out_of_range += 1
                            if out_of_range >= RANGE_FAILED_TASKS:
                                break
                        continue
                    self._assign(task, self.reports[decision.agv_id], decision, "assign", None)
                    gone.add(task)
        if gone:
            self.pending = [t for t in self.pending if t not in gone]
            self._pinned_pending -= sum(1 for t in gone if t.pinned_agv is not None)
        if self.to_wake:
            self._send_charge_first()
        if self.pending:
            self.model.check_starvation(now)

    def _choose_in_range(self, task: Task, candidates: list[Candidate]) -> Decision:
        """``Planner.choose`` among the candidates whose range fits the task (the best is
        checked; one that does not fit is passed over, and charges first when that helps)."""
        cands = list(candidates)
        failed: set[str] = set()
        while True:
            decision = self.planner.choose(task.pickup, task.dropoff, cands, self.config.load_s, self.config.unload_s)
            if decision.agv_id is None or self.range.fits(self.reports[decision.agv_id], task.pickup, task.dropoff,
                                                           task.task_id):
                return decision
            failed.add(decision.agv_id)
            # a local candidate set (``_candidates_near``) holds the best few only: go on among all
            cands = [c for c in self._all_available() if c.agv_id not in failed]
            if not cands:
                return Decision(None, math.inf, "range", None)  # every candidate out of range

    def _send_charge_first(self) -> None:
        """Idle AGVs that failed a range check a charge would fix: wake them (each asks for a
        charger on its next round; the one reporting now is sent by ``agv_idle``)."""
        woken, self.to_wake = sorted(self.to_wake), set()
        for agv_id in woken:
            if agv_id in self.idle and agv_id not in self.assigned and agv_id not in self.charger_of:
                self._links[agv_id].wake("charge")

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
            if decision.agv_id is not None and self.range.fits(self.reports[decision.agv_id], by_id[task_id].pickup,
                                                               by_id[task_id].dropoff, task_id):
                task = by_id[task_id]
                self._assign(task, self.reports[decision.agv_id], decision, "assign", None)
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

    def _assign(self, task: Task, agv: Report, decision: Decision, kind: str, previous: Report | None) -> None:
        now = self.model.env.now
        task.agv_id = agv.agv_id
        task.status = TaskStatus.ASSIGNED
        if task.assigned_s is None:
            task.assigned_s = now
        task.cost_s = decision.cost_s
        task.decided_s = now
        self.assigned[agv.agv_id] = task
        self.idle.pop(agv.agv_id, None)
        if agv.agv_id in self.charge_first:  # queued to charge first, it took a task that fits meanwhile
            self.charge_first.discard(agv.agv_id)
            self.charge_target.pop(agv.agv_id, None)
            self.charge_waiters.pop(agv.agv_id, None)
            self._queued_s.pop(agv.agv_id, None)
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
        self._links[agv.agv_id].assign(task)

    def _recheck(self, task: Task, current: Report, candidates: list[Report] | None = None) -> None:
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
        held_var = self.costs.factor_log_var(current.agv_id)
        least = min(cfg.reassign_margin + cfg.confidence_z * math.sqrt(held_var), MAX_MARGIN)  # any pair's margin
        best = self.planner.choose(task.pickup, task.dropoff, cands, cfg.load_s, cfg.unload_s,
                                   beat_s=(1.0 - least) * upper)
        now = self.model.env.now
        if best.agv_id is None:  # no switch: note the task as reassign_choice would
            self.reassign_state.record_assign(task.task_id, current.agv_id, now)
            return
        current_cost = self.planner.completion_s(current.agv_id, current.node, task.pickup, task.dropoff, 0.0,
                                                 cfg.load_s, cfg.unload_s)
        pair_var = held_var + max(self.costs.factor_log_var(a) for a in (best.agv_id, best.runner_up_agv_id)
                                  if a is not None)
        margin = min(cfg.reassign_margin + cfg.confidence_z * math.sqrt(pair_var), MAX_MARGIN) \
            if cfg.confidence_z else cfg.reassign_margin
        switch_to = reassign_choice(task.task_id, (current.agv_id, current_cost), best, margin,
                                    self.reassign_state, task.loaded, task.pinned_agv is not None, now)
        if switch_to is None:
            return
        new = self.reports[switch_to]
        if not self.range.fits(new, task.pickup, task.dropoff, task.task_id):
            return
        new_cost = best.cost_s if best.agv_id == switch_to else best.runner_up_cost_s
        decision = Decision(switch_to, new_cost, current.agv_id, current_cost)
        del self.assigned[current.agv_id]
        self._links[current.agv_id].withdraw(task)  # it stops at its next node and becomes free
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
        found: list[tuple[float, Report]] = []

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

    def _available_idle_at(self, k: int) -> Report | None:
        """The available idle AGV standing on node position ``k`` (marked), if any; the mark
        is cleared when no idle AGV stands there any more."""
        name = self.planner.costs.nodes[k]
        agv = self.idle.get(self.model.traffic_rule.holder_id(name))
        if agv is None or agv.node != name:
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
        assigned = self.assigned
        first, waiters = self.charge_first, self.charge_waiters
        return [Candidate(a.agv_id, a.node) for a in self.idle.values()
                if a.state == IDLE and a.agv_id not in assigned
                and not (charging and (a.soc < below or (a.agv_id in first and a.agv_id not in waiters)))]

    def drop_unloaded(self, task: Task) -> None:
        """The task is no longer re-assignable (loading, loaded, returned or ended)."""
        if self.unloaded.pop(task.task_id, None) is not None:
            at = self._unloaded_at.get(task.pickup)
            if at is not None:
                at.pop(task.task_id, None)
                if not at:
                    del self._unloaded_at[task.pickup]

    def task_loaded(self, task: Task) -> None:
        task.pickup_s = self.model.env.now
        task.status = TaskStatus.LOADED
        self.drop_unloaded(task)

    def task_completed(self, task: Task) -> None:
        task.dropoff_s = self.model.env.now
        task.status = TaskStatus.COMPLETED
        self.model.task_ended(task)

    def agv_idle(self, agv: Report) -> None:
        """An AGV has nothing to do: give it work, or let it take over a slow AGV's task."""
        self.idle[agv.agv_id] = agv
        if agv.node is not None:
            self._idle_mark[self.planner.node_index[agv.node]] = True
        self._note_idle_factor(agv.agv_id)
        self.dispatch()
        if agv.agv_id not in self.assigned and agv.agv_id in self.idle and self._charge_when_idle(agv):
            return
        if agv.agv_id in self.assigned or not self.unloaded or not self.available(agv):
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
        limit_s = TAKEOVER_SLACK * horizon / max(factor, 1e-6)
        promising = []
        times = self.planner.base_times_from(agv.node, list(self._unloaded_at))
        for (pickup, tasks), to_pickup in zip(self._unloaded_at.items(), times):
            if not to_pickup <= limit_s:
                continue
            for task in tasks.values():
                holder = self.reports[task.agv_id]
                if holder.agv_id == agv.agv_id or self.assigned.get(holder.agv_id) is not task or holder.node is None:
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
            if agv.agv_id in self.assigned:
                break

    def agv_halted(self, agv: Report, task: Task | None) -> None:
        self.idle.pop(agv.agv_id, None)
        self.charge_waiters.pop(agv.agv_id, None)
        if task is not None and not task.ended:
            self.drop_unloaded(task)
            # the operator returns a load that was on board to its pickup port
            task.status = TaskStatus.PENDING
            task.agv_id = None
            task.pickup_s = None
            self.model.record_event("task_returned", agv, task.pickup, task.task_id)
            self.model.ports[task.pickup].release(task)
            self._add_pending(task)
        if agv.agv_id in self.charger_of:
            self.release_charger(agv.agv_id)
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

    def _chargers_back(self) -> None:
        """A charger is believed usable again: AGVs waiting for one look again."""
        for waiter in list(self.charge_waiters):
            self._links[waiter].wake("charger")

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

    # ------------------------------------------------------------- charging
    def needs_charge(self, agv: Report) -> bool:
        """Below ``charge_below`` by the AGV's last report (the L1 does not read batteries), or
        it failed a range check that a charge would fix."""
        return self.has_chargers and (agv.soc < self.config.charge_below or (
            agv.agv_id in self.charge_first and agv.agv_id not in self.charge_waiters))

    def _charge_when_idle(self, agv: Report) -> bool:
        """After ``dispatch`` left ``agv`` without a task: charge first (a failed range check),
        or opportunity charging below ``idle_charge_below`` when a charger is free and no
        task waits. True when it was sent to a charger."""
        if not self.has_chargers or agv.node is None or agv.agv_id in self.charger_of:
            return False
        cfg = self.config
        opportunity = (agv.soc < cfg.idle_charge_below and cfg.idle_charge_below > cfg.charge_below
                       and not self.pending and len(self.charger_holder) < len(self.model.floor.chargers)
                       and not self.charge_waiters)
        if agv.agv_id not in self.charge_first and not opportunity:
            return False
        if self._go_charge(agv):
            self.idle.pop(agv.agv_id, None)
            return True
        if agv.agv_id not in self.charge_first:  # opportunity only: no queueing for it
            self.charge_waiters.pop(agv.agv_id, None)
            self._queued_s.pop(agv.agv_id, None)
        return False

    def reserve_charger(self, agv: Report) -> str | None:
        """The nearest free charger for ``agv`` (reserved), or None (then it waits for one, in
        a first-come first-served queue: a free charger goes to the AGVs queued before it)."""
        held = self.charger_of.get(agv.agv_id)
        if held is not None:
            return held
        usable = self.refusals.charger_usable
        free = [c for c in self.model.floor.chargers if c not in self.charger_holder and usable(c)]
        if self.charge_waiters and agv.agv_id != next(iter(self.charge_waiters)):
            queue = list(self.charge_waiters)
            ahead = queue.index(agv.agv_id) if agv.agv_id in self.charge_waiters else len(queue)
            if ahead >= len(free):  # the free chargers go to those ahead in the queue
                free = []
        best, best_cost = None, math.inf
        holder_id = self.model.traffic_rule.holder_id
        for charger in free:
            holder = holder_id(charger)
            if holder is not None and holder != agv.agv_id and self.reports[holder].state != IDLE:
                continue
            try:
                cost, nodes = self.planner.path(agv.agv_id, agv.node, charger)
            except ValueError:
                continue
            if self.range.enabled and self.energy.path_soc(agv.agv_id, nodes) > \
                    agv.soc - 0.5 * min(self.config.reserve_soc, agv.soc):
                continue  # range-aware: not a free charger it might not reach (it queues for a nearer one)
            if cost < best_cost:
                best, best_cost = charger, cost
        now = self.model.env.now
        if best is None:
            if agv.agv_id not in self.charge_waiters:
                self._queued_s[agv.agv_id] = now
                self.model.record_event("charge_queue", None, agv.node,
                                        f"{agv.agv_id} waits for a charger ({len(self.charge_waiters)} ahead)")
            self.charge_waiters[agv.agv_id] = agv
            return None
        self.charge_waiters.pop(agv.agv_id, None)
        since = self._queued_s.pop(agv.agv_id, now)
        waited = now - since if math.isfinite(since) else 0.0
        self.charge_sessions.append((agv.agv_id, best, waited, now))
        self.queue_wait_s[agv.agv_id] = waited
        self.idle.pop(agv.agv_id, None)
        self.charger_holder[best] = agv.agv_id
        self.charger_of[agv.agv_id] = best
        return best

    def release_charger(self, agv_id: str) -> None:
        """The AGV is done with (or never reached) its charger: the waiters look again."""
        charger = self.charger_of.pop(agv_id, None)
        if charger is not None:
            self.charger_holder.pop(charger, None)
        for waiter in list(self.charge_waiters):
            self._links[waiter].wake("charger")  # each looks again; the head of the queue wins
