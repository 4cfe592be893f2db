"""Re-assignment: when an assigned, not yet loaded task moves to a better AGV.

:func:`reassign_choice` is the rule (margin, hysteresis, a cap on switches), with its
memory :class:`ReassignState`; :class:`Reassigner` is the coordinator's side of it: which
tasks can still move, and the re-check triggers --

* on an AGV's report after an arc, when its condition factor has moved by more than half
  the margin since its task was last checked, at most every ``RECHECK_EVERY_S`` per task;
* when an AGV turns idle: it re-checks at most ``TAKEOVER_CHECKS`` tasks it might take
  over, those whose holder it might beat by the margin with ``TAKEOVER_SLACK`` of slack
  on the holder's believed remaining time (the one slack of the take-over rule: its
  search radius and its bound).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from agvfleet.assignment import Decision
from agvfleet.domain import AssignKind, Report, Task

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.coordinator import Coordinator

__all__ = ["RECHECK_EVERY_S", "TAKEOVER_CHECKS", "TAKEOVER_SLACK", "MAX_MARGIN", "MAX_SWITCHES",
           "ReassignState", "reassign_choice", "Reassigner"]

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
#: At most this many re-assignments per task.
MAX_SWITCHES = 2


@dataclass
class ReassignState:
    """Per-task re-assignment history, the memory behind :func:`reassign_choice`'s hysteresis.

    Attributes
    ----------
    holders : dict[task_id, list[agv_id]]
        Every AGV that has held the task, in order (the current one last).
    switches : dict[task_id, int]
        Re-assignments made so far (at most ``max_switches``, :data:`MAX_SWITCHES`).
    """

    max_switches: ClassVar[int] = MAX_SWITCHES
    holders: dict[str, list[str]] = field(default_factory=dict)
    switches: dict[str, int] = field(default_factory=dict)

    def record_assign(self, task_id: str, agv_id: str) -> None:
        """Note the first assignment of a task (reassign_choice notes it on first sight)."""
        if task_id not in self.holders:
            self.holders[task_id] = [agv_id]
            self.switches[task_id] = 0

    def record_holder(self, task_id: str, agv_id: str) -> None:
        """``agv_id`` got the task by an assignment -- its first, or a later one after a halted or
        broken AGV gave it back: it joins the holders (so the task is never handed back to an
        earlier one), without counting as a switch."""
        holders = self.holders.setdefault(task_id, [])
        if not holders or holders[-1] != agv_id:
            holders.append(agv_id)
        self.switches.setdefault(task_id, 0)

    def record_switch(self, task_id: str, to_agv: str) -> None:
        """Note that the task moved to ``to_agv`` (reassign_choice does it when it picks one)."""
        self.holders.setdefault(task_id, []).append(to_agv)
        self.switches[task_id] = self.switches.get(task_id, 0) + 1

    def history(self, task_id: str) -> tuple[str, ...]:
        """The AGVs that have held the task, in order."""
        return tuple(self.holders.get(task_id, ()))


def reassign_choice(task_id: str, current: Any, best: Decision, margin: float, state: ReassignState,
                    loaded: bool, pinned: bool) -> str | None:
    """The AGV a task should switch to now, or None to keep it where it is.

    ``current`` is the holder and its believed completion time: anything with
    ``agv_id`` and ``cost_s`` (a :class:`Decision`) or a tuple ``(agv_id, cost_s)``;
    ``best`` a :meth:`Planner.choose` decision over the other AGVs (compare like with
    like: both completion times from now). Rules, in order:

    1. never once the task is loaded; never for a pinned task;
    2. the options are ``best.agv_id`` then ``best.runner_up_agv_id``, skipping the
       current holder and -- hysteresis -- *every AGV that has held this task before*
       (a task is never handed back, so A -> B -> A ping-pong and any longer cycle
       are impossible);
    3. at most ``state.max_switches`` switches per task;
    4. an option wins only if ``option_cost_s < (1 - margin) * current_cost_s``
       (strictly better by more than the fraction ``margin``).

    The first option passing all rules is returned and recorded in ``state``.

    >>> st = ReassignState()
    >>> reassign_choice("T1", ("AGV6", 100.0), Decision("AGV7", 80.0, None, None), 0.10, st,
    ...                 loaded=False, pinned=False)
    'AGV7'
    >>> reassign_choice("T1", ("AGV7", 80.0), Decision("AGV6", 10.0, None, None), 0.10, st,
    ...                 loaded=False, pinned=False) is None      # never handed back
    True
    """
    if isinstance(current, tuple):
        cur_agv, cur_cost = current
    else:
        cur_agv, cur_cost = current.agv_id, current.cost_s
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not 0.0 <= margin < 1.0:
        raise ValueError(f"margin={margin!r} must be a fraction in [0, 1)")
    if cur_cost is None or isinstance(cur_cost, bool) or not isinstance(cur_cost, (int, float)) \
            or math.isnan(cur_cost) or cur_cost < 0:
        raise ValueError(f"current cost_s={cur_cost!r} must be a number of seconds >= 0 (inf allowed)")
    state.record_assign(task_id, cur_agv)
    if loaded or pinned:
        return None
    if state.switches.get(task_id, 0) >= state.max_switches:
        return None
    held = state.holders[task_id]
    threshold = (1.0 - margin) * cur_cost
    for agv, cost in ((best.agv_id, best.cost_s), (best.runner_up_agv_id, best.runner_up_cost_s)):
        if agv is None or cost is None or agv == cur_agv or agv in held:
            continue
        if cost < threshold:
            state.record_switch(task_id, agv)
            return agv
    return None


class Reassigner:
    """The coordinator's re-assignment: the re-assignable tasks, the re-check triggers, the switch.

    A task is re-assignable from its assignment until its AGV starts loading (``unloaded``,
    also by pickup node, with a lazy max-heap of the believed completion instants, so that
    an idle AGV looks only at pickups it can reach in time, never at the whole fleet).
    ``made`` counts the re-assignments; ``takeover_checks`` the exact re-checks idle AGVs ran.
    """

    def __init__(self, coordinator: "Coordinator") -> None:
        self.c = coordinator
        self.state = ReassignState()
        self.unloaded: dict[str, Task] = {}  # assigned, not yet loaded (re-assignable)
        self._unloaded_at: dict[str, dict[str, Task]] = {}  # the same by pickup node
        self._unloaded_ends: list[tuple[float, int, Task]] = []  # (-believed completion instant, push, task)
        self._pushes = 0
        self._factor_at_check: dict[str, float] = {}  # agv -> its factor when its task was last checked
        self._checked_s: dict[str, float] = {}  # task -> last report-triggered re-check
        self.made = 0
        self.takeover_checks = 0

    def assigned(self, task: Task, agv_id: str, kind: AssignKind, now: float) -> None:
        """``task`` was just given to ``agv_id`` (``kind``: ``assign`` or ``reassign``)."""
        if task.pinned_agv is None:
            self.unloaded[task.task_id] = task
            self._unloaded_at.setdefault(task.pickup, {})[task.task_id] = task
            self._pushes += 1
            heapq.heappush(self._unloaded_ends, (-(task.cost_s + now), self._pushes, task))
            if kind == AssignKind.ASSIGN:
                self.state.record_holder(task.task_id, agv_id)
        self._factor_at_check[agv_id] = self.c.costs.factor(agv_id)

    def drop(self, task: Task) -> None:
        """The task is no longer re-assignable (loading, loaded, returned or ended)."""
        if self.unloaded.pop(task.task_id, None) is not None:
            at = self._unloaded_at.get(task.pickup)
            if at is not None:
                at.pop(task.task_id, None)
                if not at:
                    del self._unloaded_at[task.pickup]

    def after_arc(self, agv: Report) -> None:
        """After an arc: re-check the AGV's task only on news -- its condition moved by half the
        margin since the last check, and not more often than every ``RECHECK_EVERY_S`` per task."""
        c = self.c
        task = c.assigned.get(agv.agv_id)
        if task is not None and c.idle and task.task_id in self.unloaded:
            factor = c.costs.factor(agv.agv_id)
            last = self._factor_at_check.get(agv.agv_id, 1.0)
            now = c.model.env.now
            if abs(factor - last) > 0.5 * c.config.reassign_margin * last and \
                    now - self._checked_s.get(task.task_id, -math.inf) >= RECHECK_EVERY_S:
                self._factor_at_check[agv.agv_id] = factor
                self._checked_s[task.task_id] = now
                self.recheck(task, agv)

    def _horizon(self, now: float) -> float | None:
        """The longest believed remaining time of a re-assignable task (s; None if there is none)."""
        ends = self._unloaded_ends
        while ends and not (self.unloaded.get(ends[0][2].task_id) is ends[0][2]
                            and ends[0][2].cost_s + ends[0][2].decided_s == -ends[0][0]):
            heapq.heappop(ends)  # stale: loaded, ended, or re-decided since pushed
        if not ends:
            return None
        latest = ends[0][2]
        return latest.cost_s - (now - latest.decided_s)

    def take_over(self, agv: Report) -> None:
        """An idle AGV without a task: re-check the few tasks it might take over.

        One search from the idle AGV bounds its completion of every re-assignable task; only
        tasks it could win by the margin, with ``TAKEOVER_SLACK`` on the holder's believed
        remaining time, are candidates, and only the ``TAKEOVER_CHECKS`` most promising get an
        exact re-check (so an AGV becoming idle costs the same in a fleet of 10 or of 1,000).
        """
        c = self.c
        if not self.unloaded:
            return
        now = c.model.env.now
        handling = c.config.load_s + c.config.unload_s
        factor = c.costs.factor(agv.agv_id)
        keep = 1.0 - c.config.reassign_margin
        horizon = self._horizon(now)
        if horizon is None or not horizon > handling:
            return
        limit_s = TAKEOVER_SLACK * horizon / max(factor, 1e-6)
        promising = []
        times = c.planner.base_times_from(agv.node, list(self._unloaded_at))
        for (pickup, tasks), to_pickup in zip(self._unloaded_at.items(), times):
            if not to_pickup <= limit_s:
                continue
            for task in tasks.values():
                holder = c.reports[task.agv_id]
                if holder.agv_id == agv.agv_id or c.assigned.get(holder.agv_id) is not task or holder.node is None:
                    continue
                if task.leg_base_s is None:
                    task.leg_base_s = c.planner.base_leg(task.pickup, task.dropoff)
                bound = factor * (to_pickup + c.costs.load_multiplier(agv.agv_id, task.load) * task.leg_base_s) + handling
                remaining = task.cost_s - (now - task.decided_s)
                if bound < keep * remaining * TAKEOVER_SLACK:  # slack: the holder may be slower than believed
                    promising.append((bound / remaining, task.task_id, task, holder))
        promising.sort(key=lambda item: item[:2])
        for _, _, task, holder in promising[:TAKEOVER_CHECKS]:
            self.takeover_checks += 1
            self.recheck(task, holder, [agv])
            if agv.agv_id in c.assigned:
                break

    def _margins(self, current: Report) -> tuple[float, float]:
        """The holder's belief variance (log factor) and the least margin any pair with it needs."""
        cfg = self.c.config
        held_var = self.c.costs.factor_log_var(current.agv_id)
        return held_var, min(cfg.reassign_margin + cfg.confidence_z * math.sqrt(held_var), MAX_MARGIN)

    def recheck(self, task: Task, current: Report, candidates: list[Report] | None = None) -> None:
        """Re-assign ``task`` if a candidate's estimated completion beats the current AGV's.

        ``candidates=None``: the idle AGVs among which ``choose`` decides as among all
        (the coordinator's ``candidates.near``), found by a search near the pickup.
        """
        c, cfg = self.c, self.c.config
        if current.node is None:
            return
        if candidates is None:
            cands = c.candidates.near(task, c.clearing.slack_s(task))
        else:
            cands = [c.candidates.candidate(a) for a in candidates if c.available(a)]
        if not cands:
            return
        cands = c.clearing.apply(task, cands)
        # only a candidate beating the holder by the margin matters: bounded by the holder's
        # time along its base routes, choose() rules most re-checks out before any search
        held = c.candidates.candidate(current)  # (given it while under way: from its arc's end)
        upper = c.planner.completion_upper_s(current.agv_id, held.node, task.pickup, task.dropoff, held.ready_in_s,
                                             cfg.load_s, cfg.unload_s, task.load)
        held_var, least = self._margins(current)
        best = self._seen(c.planner.choose(task.pickup, task.dropoff, cands, cfg.load_s, cfg.unload_s,
                                           beat_s=(1.0 - least) * upper, load=task.load))
        if best.agv_id is None:  # no switch: the task is noted all the same
            self.state.record_assign(task.task_id, current.agv_id)
            return
        current_cost = c.planner.completion_s(current.agv_id, held.node, task.pickup, task.dropoff, held.ready_in_s,
                                              cfg.load_s, cfg.unload_s, task.load)
        pair_var = held_var + max(c.costs.factor_log_var(a) for a in (best.agv_id, best.runner_up_agv_id)
                                  if a is not None)
        margin = min(cfg.reassign_margin + cfg.confidence_z * math.sqrt(pair_var), MAX_MARGIN) \
            if cfg.confidence_z else cfg.reassign_margin
        switch_to = reassign_choice(task.task_id, (current.agv_id, current_cost), best, margin,
                                    self.state, task.loaded, task.pinned_agv is not None)
        if switch_to is not None:
            self._switch(task, current, best, switch_to, current_cost)

    def _seen(self, best: Decision) -> Decision:
        """``best`` without the AGVs the L1 has no report of yet (``coordinator.switch_needs_report``).

        Before its first report an AGV's costs are its type's reference, a fresh AGV's, while the
        AGV that holds the task has shown its condition: a switch would compare the known with the
        assumed. In a fleet where no AGV is the reference (tyre wear drawn in [0, 0.9)) such
        switches made ``estimated``'s lead times 1.13x ``euclidean``'s, and 0.97x without them
        (``python benchmarks/leadtime_ratio.py --seeds 12 --rate 10 --wear 0.9``). The paper's
        AGV#6 / AGV#7 swap is between two AGVs both seen drive. But where the unseen AGVs really
        are fresh (Experiment III's drained-and-fresh fleets) the paper's switches pay, so the rule
        is off by default. Under euclidean and static every AGV counts as seen
        (:meth:`CostModel.has_reported`).
        """
        costs = self.c.costs
        if not self.c.config.switch_needs_report:
            return best
        ranked = [(a, cost) for a, cost in ((best.agv_id, best.cost_s), (best.runner_up_agv_id, best.runner_up_cost_s))
                  if a is not None and costs.has_reported(a)]
        if len(ranked) == 2:
            return best
        if not ranked:
            return Decision(None, math.inf, None, None)
        return Decision(ranked[0][0], ranked[0][1], None, None)

    def _switch(self, task: Task, current: Report, best: Decision, switch_to: str, current_cost: float) -> None:
        """Move ``task`` from ``current`` to ``switch_to`` (if its range fits the task)."""
        c = self.c
        new = c.reports[switch_to]
        if not c.dispatcher.reachable(task, new) or \
                not c.range.fits(new, task.pickup, task.dropoff, task.task_id, task.load):
            return  # (cut off from it by arcs believed closed, or out of range)
        new_cost = best.cost_s if best.agv_id == switch_to else best.runner_up_cost_s
        decision = Decision(switch_to, new_cost, current.agv_id, current_cost)
        del c.assigned[current.agv_id]
        c.links[current.agv_id].withdraw(task)  # it stops at its next node and becomes free
        self.made += 1
        c.assign(task, new, decision, AssignKind.REASSIGN, current)
