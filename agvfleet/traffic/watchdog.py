"""The PIBT rule's progress watchdog: priority, a way round, and lifts as the last resort.

Every ``WATCHDOG_S / 4`` it looks at each AGV with a goal. One whose cost-to-go has not
fallen for ``WATCHDOG_S`` gets the top priority and a private cost-to-go field round the
AGVs that cannot move (loading, unloading, charging, halted), recorded as a ``watchdog``
event; the AGVs it helped rank by when it did, the first highest, so the order among them never
flips (PIBT brings its top AGV to its goal only while it stays on top). One whose last
``DESCENT_ARCS`` arrivals each brought it closer regains ground: no plan nor lift is due for it.
And no lift is due while an AGV it helped before (ranked above) makes progress: that one gets
through first, as PIBT's top does, and the AGVs behind it wait their turn -- a queue at a
bottleneck is no deadlock (up to ``LIFT_BY_S``). One still without progress ``PLAN_AFTER_S`` later gets a joint plan with the AGVs
round it (:mod:`agvfleet.traffic.joint`), and one still without progress ``LIFT_AFTER_S``
after its watchdog event is lifted -- both only where the theory gives no guarantee (:attr:`Watchdog.guaranteed`): an operator lifts the AGV in its way to the
nearest free node off its way, or it past them along its way, or it to the free node nearby
closest to its goal (``watchdog`` + ``lift`` events). Where there is no guarantee, an AGV that
arrives at one node ``CIRCLING_VISITS`` times without progress (it goes round in circles: a
livelock, which a time bound sees late) gets the priority and is due a plan at once. Progress,
or a lift, starts a new episode. A lift that is due while the AGV drives waits for it to stop (it holds still); one
that cannot be made now is looked at again ever more rarely. The joint-plan searches of one
look share a budget (``joint.LOOK_STATES`` states), the AGV stalled longest first; after a look
whose searches found nothing the next one has half as many (down to a quarter), until one
finds a plan again: a crowd without a plan costs little time per look. A search the budget cut
short, or one that other plans block, is made again on the next looks, up to ``LIFT_BY_S``,
before an operator is called. A running plan is dropped for an AGV stalled longer only when,
without it, that AGV has a plan (tried first, started at once). On a floor whose longest arc
takes the fleet's slowest vehicle long at its top speed, every one of these times stretches
(:func:`time_scale`): behind an AGV driving such an arc, waiting is the queue moving.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Generator

from agvfleet.traffic.admission import CALM_S, HOLD_S, JAMS_TO_CUT, Admission
from agvfleet.traffic.joint import LOOK_STATES, JointPlan, NoPlan, SearchBudget, plan_for, plans_in_the_way
from agvfleet.traffic.guarantee import Guarantee
from agvfleet.traffic.walker import EXTENDED, NO_GOAL, RETRY_S, Walker

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.traffic.pibt import PibtRule

__all__ = ["Watchdog", "WATCHDOG_S", "PLAN_AFTER_S", "LIFT_AFTER_S", "LIFT_BY_S", "CIRCLING_VISITS"]

#: An AGV with a goal whose cost-to-go has not fallen for this long (s) gets the watchdog's help.
WATCHDOG_S = 120.0
#: ... gets a joint plan with the AGVs round it if it still makes none this much longer (s) ...
PLAN_AFTER_S = 60.0
#: ... and is lifted by an operator if it still makes none this much longer (s) -- unless a
#: plan for an AGV stalled longer keeps what it needs; but never later than ``LIFT_BY_S`` (s).
LIFT_AFTER_S = 240.0
LIFT_BY_S = 3 * (WATCHDOG_S + LIFT_AFTER_S)
#: The four, in that order (stretched on floors of long arcs: :func:`time_scale`).
TIMES = (WATCHDOG_S, PLAN_AFTER_S, LIFT_AFTER_S, LIFT_BY_S)
#: An AGV that arrives at one node this often without progress toward its goal goes round in
#: circles: on a floor without the guarantee it gets the watchdog's help (priority, then a joint
#: plan) at once, whatever the time. Backing down a lane and coming back visits each node twice.
CIRCLING_VISITS = 3
#: An AGV whose last this many arrivals each brought it closer to its goal is regaining ground
#: (pushed back by one of higher priority, say): no plan nor lift is due for it while it does.
DESCENT_ARCS = 3
#: The watchdog's times stretch where the floor's longest arc, at the top speed of the fleet's
#: slowest vehicle type, takes more than ``WATCHDOG_S / STALL_ARCS``: an AGV waiting behind
#: another on such an arc (an airport's 33 m lanes, paper robots at 29 cm/s: 115 s) is in a slow
#: queue, not a jam, and help it does not need scatters the queue (:func:`time_scale`).
STALL_ARCS = 2.0


def time_scale(longest_arc_cm: float, slowest_cm_s: float) -> float:
    """How much the watchdog's times (``WATCHDOG_S``, ``PLAN_AFTER_S``, ``LIFT_AFTER_S``,
    ``LIFT_BY_S``, its look period) stretch: at least 1, and enough that ``STALL_ARCS`` drives of
    the longest arc (cm) at ``slowest_cm_s`` fit in ``WATCHDOG_S``.

    >>> time_scale(100.0, 120.0), round(time_scale(3336.4, 28.77), 3)
    (1.0, 1.933)
    """
    if not (slowest_cm_s > 0.0 and math.isfinite(longest_arc_cm)):
        return 1.0
    return max(1.0, STALL_ARCS * longest_arc_cm / slowest_cm_s / WATCHDOG_S)


def fleet_time_scale(model) -> float:
    """:func:`time_scale` of ``model``'s floor and fleet (its vehicle types' top speeds)."""
    speeds = [model.scenario.vehicle_type(spec.type).max_speed_cm_s for spec in model.vehicle_specs]
    lengths = [d["length"] for _, _, d in model.floor.graph.edges(data=True)]
    return time_scale(max(lengths, default=0.0), min(speeds, default=math.inf))


def _no_progress(w: Walker, stalled_s: float, nodes: list[str], watch_s: float) -> str:
    """Why ``w`` gets help: how long it made no progress, and whether it went round in circles."""
    why = f"no progress toward {nodes[w.goal]} for {stalled_s:.0f} s"
    if stalled_s < watch_s and w.circling(CIRCLING_VISITS):
        why += f", round in circles ({w.revisits} arrivals at one node)"
    return why


def _moving_top(driving: list[Walker], now: float, watch_s: float) -> tuple:
    """The highest priority among the AGVs the watchdog helps that made progress in the last
    ``watch_s / 2`` or drive an arc that brings them closer (``()``: none). One bound for its
    charger in its reserve (boost 2) counts only while the watchdog helps it."""
    return max((w.own for w in driving if (w.own[1] == 1 or w.escalated) and (now - w.progress_s < watch_s / 2 or (
        w.mode == EXTENDED and w.field[w.head] < w.best_s - 1e-9))), default=())


class Watchdog:
    """The progress watchdog of one :class:`~agvfleet.traffic.pibt.PibtRule` (module docstring).

    Attributes
    ----------
    events : int
        Interventions so far (priority raised, or a lift).
    longest_stall_s : float
        The longest an AGV with a goal went without progress, as the watchdog saw it (s).
    """

    def __init__(self, rule: "PibtRule"):
        self.rule = rule
        self.board = rule.board  # who is where
        self.search = rule.search  # the PIBT search it steps into
        self.events = 0
        self.plans = 0
        self.no_plan: dict[int, NoPlan] = {}  # walker index -> why its last look found no joint plan
        self.longest_stall_s = 0.0
        self._guarantee = Guarantee(self.board.fields.costs)
        self._process = None
        self.budget = SearchBudget(LOOK_STATES)  # the joint-plan searches' states left in this look
        self._look_states = LOOK_STATES  # ... given at the start of the next look
        self.admission: Admission | None = None  # the cap on AGVs at work, once the floor needs one
        self.scale: float | None = None  # fleet_time_scale, set at the first start (the fleet is known then)
        self.times = TIMES  # ... and TIMES x scale

    def start(self) -> None:
        """Watch (again): an AGV has a goal. The watchdog stops when none has."""
        if self.scale is None:
            self.scale = fleet_time_scale(self.rule.model)
            self.times = tuple(t * self.scale for t in TIMES)
        if self._process is None:
            self._process = self.rule.env.process(self._watch())

    @property
    def guaranteed(self) -> bool:
        """True when the theory guarantees every AGV reaches its goal here, on the floor as the
        L1 believes it now (:mod:`agvfleet.traffic.guarantee`). Then the watchdog never plans
        nor lifts."""
        return self._guarantee.holds(self.rule.walkers.values())

    @property
    def floor_guaranteed(self) -> bool:
        """The guarantee judged on the floor alone (its closures, not the AGVs standing still)."""
        return self._guarantee.floor_holds(len(self.rule.walkers))

    def _watch(self) -> Generator:
        """Every ``WATCHDOG_S / 4``: help AGVs that have made no progress toward their goal."""
        env = self.rule.env
        watch_s, plan_after_s, lift_after_s, lift_by_s = self.times
        while True:
            yield env.timeout(watch_s / 4)
            now = env.now
            driving = [w for w in self.rule.walkers.values()
                       if w.goal != NO_GOAL and w.alive and not w.evacuating and w.plan is None]
            if not driving:
                self._process = None
                return
            self.budget, plans_before = SearchBudget(self._look_states), self.plans
            due = []  # plans and lifts: the AGV stalled longest first (it has the search budget first)
            guaranteed = None  # (judged once a look, and only when it matters: it looks at the whole floor)
            fields = self.board.fields  # cut off by arcs believed closed: no stall, no move; it waits for one open
            cut = {w.index for w in driving if fields.closed and fields.to_goal(w.goal, now)[w.tail] == math.inf}
            moving = _moving_top([w for w in driving if w.index not in cut], now, watch_s)
            for w in driving:
                if w.mode == EXTENDED and w.field[w.head] < w.best_s - 1e-9:
                    continue  # it drives an arc that brings it closer: progress (counted on arrival)
                if w.index in cut:  # (no stall counted)
                    w.progress_s = now
                    continue
                stalled = now - w.progress_s
                if stalled > self.longest_stall_s:
                    self.longest_stall_s = stalled
                circling = w.circling(CIRCLING_VISITS)
                if circling and guaranteed is None:
                    guaranteed = self.guaranteed
                circling = circling and not guaranteed
                if w.escalated == 0 and (stalled >= watch_s or circling):
                    self._escalate(w, stalled)
                if w.escalated and (stalled >= watch_s + plan_after_s or circling) and (
                        circling or not w.descending(now, DESCENT_ARCS, watch_s / 4)):
                    due.append((w.progress_s, w.index, w))  # (one driving back toward its goal now is not due)
            if guaranteed is None:
                guaranteed = self.guaranteed if due or self.admission is not None else True
            if guaranteed:
                due = []
            for _, _, w in sorted(due, key=lambda d: d[:2]):
                if w.plan is not None or not w.alive or w.goal == NO_GOAL:
                    continue  # a plan for an AGV stalled longer moves it now
                stalled = now - w.progress_s
                if stalled >= watch_s + lift_after_s and (stalled >= lift_by_s or not moving > w.own):
                    self._lift_again(w, w.goal)  # (while one the watchdog helped before moves on, it waits its turn)
                else:
                    self._plan(w, stalled) or self._preempt(w, stalled)  # (again every round until one is found)
            self._admit(now, len(due), guaranteed)
            goals = [self.board.nodes[w.goal] for _, _, w in due if w.goal != NO_GOAL]
            inside = [(w.agv.agv_id, self.board.nodes[w.tail]) for _, _, w in due if w.goal != NO_GOAL]
            self.rule.model.coordinator.port_caps.jams(now, goals, inside)  # (the caps per port follow too)
            if self.plans > plans_before:
                self._look_states = LOOK_STATES
            elif self.budget.states < self._look_states:  # it searched and found nothing: a crowd
                self._look_states = max(LOOK_STATES // 4, self._look_states // 2)  # that has no plan now
            self.search.run()

    def _admit(self, now: float, jammed: int, guaranteed: bool) -> None:
        """Feed the look to the cap on AGVs at work (:mod:`agvfleet.traffic.admission`) where
        the scenario asks for it and the floor has no guarantee (a cap from a spell without it
        goes when the guarantee is back); a raised cap dispatches."""
        model = self.rule.model
        if model.config.admission != "auto" or (guaranteed and self.admission is None):
            return
        if self.admission is None:
            self.admission = Admission(len(self.rule.walkers))
        coordinator = model.coordinator
        at_work = len(coordinator.assigned)
        if guaranteed:
            change = self.admission.lift()
        else:
            change = self.admission.look(now, jammed, at_work)
        if change is not None:
            why = (f"an AGV needed a joint plan or a lift on {JAMS_TO_CUT} looks in {HOLD_S:.0f} s" if change == "cut"
                   else "the floor has its guarantee again" if guaranteed else f"no jam for {CALM_S:.0f} s")
            model.record_event("admission", None, "", f"{change}: at most {self.admission.cap} of "
                               f"{self.admission.fleet_size} AGVs at work ({at_work} now), {why}")
        if change == "raised":
            coordinator.dispatch()

    def _escalate(self, w: Walker, stalled_s: float) -> None:
        """Top priority, and a way round the AGVs that cannot move (loading, charging, halted)."""
        w.escalated = 1
        self.events += 1
        still = {i for i, b in enumerate(self.board.at) if b is not None and b is not w and not b.movable}
        w.field = self.board.fields.avoiding(w.goal, still)
        if not math.isfinite(w.field[w.tail]):
            w.field = self.board.fields.to_goal(w.goal, self.rule.env.now)
        w.own = (1, max(w.own[1], 1), -self.rule.env.now, -w.index)  # below the AGVs it helped before: no flips
        if w.mode != EXTENDED:
            self.search.detach(w)  # with a priority above its tree's, it is a root of its own
            self.search.restart(w)  # choose again on the new field
        if w.ptmp < w.own and w.parent is w:
            w.ptmp = w.own
        why = _no_progress(w, stalled_s, self.board.nodes, self.times[0])
        self.rule.model.record_event("watchdog", w.agv, self.board.nodes[w.tail],
                                     f"{why}: top priority, around {len(still)} AGVs that cannot move")
        self.search.schedule(w)

    def _plan(self, w: Walker, stalled_s: float, plan: JointPlan | None = None) -> bool:
        """Start a joint plan with the AGVs round it (:mod:`agvfleet.traffic.joint`), if one
        exists (``plan``: one found already); else remember why not."""
        if self._carried(w):
            return False
        w.escalated = 2
        plan = plan if plan is not None else plan_for(self.rule, w, self.budget)
        if isinstance(plan, NoPlan):
            self.no_plan[w.index] = plan
            return False
        self.no_plan.pop(w.index, None)
        self.events += 1
        self.plans += 1
        others = ", ".join(b.agv.agv_id for b in plan.walkers[1:]) or "no other AGV"
        why = _no_progress(w, stalled_s, self.board.nodes, self.times[0])
        self.rule.model.record_event("watchdog", w.agv, self.board.nodes[w.tail],
                                     f"{why}: joint plan of {len(plan.moves)} moves with {others}")
        plan.start()
        return True

    def _preempt(self, w: Walker, stalled_s: float) -> bool:
        """``w`` found no plan because other plans keep nodes it needs: plans for AGVs stalled
        less long give way to one for it -- if, without them, there is one (else they run on,
        and free its way when done)."""
        no_plan = self.no_plan.get(w.index)
        if no_plan is None or not no_plan.soon or self._carried(w):
            return False
        younger = plans_in_the_way(self.rule, w)
        trial = plan_for(self.rule, w, self.budget, frozenset(younger)) if younger else None
        if not isinstance(trial, JointPlan):
            return False
        for plan in younger:  # (nobody moves before the new plan starts: it still fits)
            plan.abort(f"{w.agv.agv_id} has been without progress longer", search=False)
        return self._plan(w, stalled_s, trial)

    def _lift(self, w: Walker, stalled_s: float) -> None:
        """The last resort: an operator lifts the AGV in its way (on the next node of its way)
        to the nearest free node off that way; or the stalled AGV past it, to the free node of
        its way closest to its goal (a single lane); or else the stalled AGV to the free node
        nearby closest to its goal."""
        no_plan = self.no_plan.pop(w.index, None)
        why = (f"no progress toward {self.board.nodes[w.goal]} for {stalled_s:.0f} s"
               + (f" and no joint plan ({no_plan.why})" if no_plan else "") + ": operator lift of ")
        way = self.board.way(w)
        first = next((k for k, v in enumerate(way) if k and self.board.at[v] is not None), len(way))
        blocker = self.board.at[way[first]] if first < len(way) else None
        if blocker is not None and not (blocker.movable and blocker.alive and blocker.mode != EXTENDED):
            blocker = None
        target = self._nearest_free(blocker.tail, set(way)) if blocker is not None else None
        if target is not None:
            self._carry(blocker, target, why + f"{blocker.agv.agv_id} (in its way) to {self.board.nodes[target]}")
            self._rearm(w)
            return
        ahead = [v for v in way[first:] if self.board.at[v] is None and self.board.reserved[v] is None]  # past the first AGV in its way
        if ahead:
            target = min(ahead, key=lambda v: (w.field[v], v))
            self._carry(w, target, why + f"it past the AGVs in its way to {self.board.nodes[target]}")
            self._rearm(w)
            return
        target = self._lift_target(w)
        if target is None:
            # nothing to lift now (the AGVs around it keep moving, or the floor is full): it holds
            # still, so that what moves round it settles, and is looked at again soon
            if all(b is not None for b in self.board.at):
                self.rule.note_stuck(w.agv, f"no progress toward {self.board.nodes[w.goal]} for {stalled_s:.0f} s "
                                       "and no free node on the floor")
            if w.mode != EXTENDED:
                w.movable, w.hold = False, True
                self.search.release_children(w)
                self.search.cancel_request(w)
                self.search.detach(w)
            w.lift_tries += 1  # ever more rarely: an impossible jam costs a few events a day
            timer = self.rule.env.timeout(RETRY_S * 2 ** min(w.lift_tries, 8))
            timer.callbacks.append(lambda _e, w=w, goal=w.goal: self._lift_again(w, goal))
            return
        self._carry(w, target, why + f"it to {self.board.nodes[target]}")
        self._rearm(w)

    def _rearm(self, w: Walker) -> None:
        """After a lift the watchdog watches ``w`` afresh (a new episode, its own field); held
        still for the operator, and not lifted itself, it moves again."""
        if w.hold and not self._carried(w):
            w.movable = True
            self.search.schedule(w)
        w.escalated, w.progress_s, w.hold, w.lift_tries = 0, self.rule.env.now, False, 0
        if w.goal != NO_GOAL:
            w.follow(self.board.fields.to_goal(w.goal, self.rule.env.now))
            if w.field[w.tail] < w.best_s:
                w.best_s, w.best_node = w.field[w.tail], w.tail

    def _lift_again(self, w: Walker, goal: int) -> None:
        """A lift is due for ``w``: now, or as soon as it stands still (not while it drives)."""
        if not (w.alive and w.goal == goal and w.escalated and w.plan is None) or self._carried(w):
            return
        if w.mode == EXTENDED:  # it stops at the end of this arc, then the operator comes
            w.hold = True
            timer = self.rule.env.timeout(RETRY_S)
            timer.callbacks.append(lambda _e, w=w, goal=goal: self._lift_again(w, goal))
            return
        stalled_s = self.rule.env.now - w.progress_s
        if not self._plan(w, stalled_s):
            no_plan = self.no_plan.get(w.index)
            if self._preempt(w, stalled_s):
                self.search.run()
                return
            no_plan = self.no_plan.get(w.index)
            if no_plan is not None and no_plan.soon and stalled_s < self.times[3]:
                # what blocks it ends soon (older plans, a load): the next round looks again
                if w.hold:
                    w.hold, w.movable = False, True
                    self.search.schedule(w)
                    self.search.run()
                return
            self._lift(w, stalled_s)
        self.search.run()

    def _nearest_free(self, start: int, banned: set[int]) -> int | None:
        """The nearest free node (arcs either way) from ``start`` outside ``banned``: junctions first."""
        board = self.board
        for ring in board.rings(start):
            found = [(board.rank[j], j) for j in ring
                     if board.at[j] is None and board.reserved[j] is None and j not in banned]
            if found:
                return min(found)[1]
        return None

    @staticmethod
    def _carried(w: Walker) -> bool:
        """An operator is about to carry ``w``, or carries it now."""
        return w.agv.lift_to is not None or w.agv.node is None

    def _carry(self, w: Walker, target: int, why: str) -> None:
        """An operator takes ``w`` off the floor to ``target`` (reserved for it now); the
        watchdog starts afresh for it (and for the AGV it lifted it for)."""
        w.escalated, w.progress_s, w.hold, w.lift_tries = 0, self.rule.env.now, False, 0
        w.movable = False  # it does not act until it is put down
        self.search.release_children(w)
        self.search.cancel_request(w)
        self.search.detach(w)
        self.board.occupy(w, target)
        w.agv.lift_to = self.board.nodes[target]
        self.rule.model.record_event("watchdog", w.agv, self.board.nodes[w.tail], why)
        w.agv.wake("lift")

    def _lift_target(self, w: Walker) -> int | None:
        """The free node closest to the goal among the nearest free ones (breadth first, 3 rings)."""
        board, found = self.board, []
        for ring in board.rings(w.tail):
            found += [(w.field[j], j) for j in ring
                      if board.at[j] is None and board.reserved[j] is None and math.isfinite(w.field[j])]
            if len(found) >= 3:
                break
        return min(found)[1] if found else None
