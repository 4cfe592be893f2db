"""Range-aware dispatch and the charging rules of the L1 controller.

The rules (defaults in :class:`agvfleet.scenario.CoordinatorConfig`):

* **Range check** (``range_aware: true``, on a floor with chargers;
  :class:`agvfleet.range_check.RangeGuard`). An AGV is a candidate for a task only if
  ``reported SoC - E(here -> pickup) - E(pickup -> dropoff) - E(dropoff -> nearest charger) -
  E(round) >= reserve_soc`` (0.10), every ``E`` the charge its
  :class:`agvfleet.energy.EnergyModel` predicts along the route the planner would give it
  (the nearest charger: by believed time from the dropoff). The round is the shortest one from
  in front of that charger back to it (:func:`agvfleet.routing.go_round`): what the AGV drives,
  pushed on, should it find the charger held -- on a one-way loop with the charger on a spur, the
  whole loop (for a worn pack a good part of its charge); on two-way arcs one arc and back, next
  to nothing. An AGV chosen for a task that
  does not fit is passed over for it; if the task would fit after a charge
  (``need <= charge_to - reserve_soc``) it goes to charge first, so it comes back as a
  candidate. While it queues for a charger it stays a candidate for the tasks that do fit
  (taking one leaves the queue). Candidates are ranked as before (earliest believed
  completion).
* **Chargers are a resource**: one AGV per charger (reserved from the moment it is sent);
  an AGV that needs one and finds none free waits in a first-come first-served queue; a
  charger that frees goes to the head of the queue (the nearest free one by believed time --
  one no AGV stands on first: an idle AGV pushed off its charger drives, and drains, for the one
  that takes it -- among those it is predicted to reach with half the reserve left; a farther free charger
  it might not reach is not taken while a nearer one, held now, is within that margin: it
  queues for that one. With no charger within the margin it takes the nearest free one it is
  predicted to reach at all -- standing idle only drains it, and it would hold the queue).
* **When to charge**: below ``charge_below`` (0.20) by its last report (to ``charge_to``);
  after failing a range check that a charge would fix (a detour: to the task's charge +
  ``reserve_soc`` + ``CHARGE_FIRST_TOPUP`` (0.25), at most ``charge_to``); idle with nothing to do below
  ``idle_charge_below`` (opportunity charging, off by default). A charger stops at ``charge_to``
  (0.95).
* **Stranded**: an AGV whose predicted charge to every charger exceeds its reported SoC is
  not sent to one (it would halt on the way): it stays where it is (an event says so).
* **Sufficiently charged** (``charge_enough``, off by default; openTCS's "sufficiently
  recharged" level): a charging AGV the L1 believes at or above it -- its SoC at the start of
  the charge plus its type's rated charger rate times the time since, which an aged pack
  beats -- is taken off its charger when a task waits that no idle AGV took and its range fits
  (of the first ``UNPLUG_LOOKS`` pending), or when another AGV queues for a charger with less
  than that (two above it would take turns on the charger for ever). Without it, an AGV that
  charges by opportunity is sufficiently charged at ``charge_below``, the SoC it may work at
  anyway: a task that waits takes it off its charger (else a fleet that charges while no task
  waits has no AGV for the tasks that come: all of it charges to ``charge_to``).
* **Inside the reserve, first** (:class:`ReserveSwap`; whatever ``charge_enough``): a queued AGV
  whose reported SoC, less a round in front of its nearest charger, is below ``reserve_soc`` is
  critical -- every push while it waits (on a one-way loop every AGV in the way is pushed on
  round it) drains it toward a halt. A charging AGV believed ``UNPLUG_GAIN`` above both
  ``charge_below`` and ``reserve_soc`` plus a round in front of its charger, after gaining
  ``UNPLUG_GAIN`` on the charger, whose range fits the first waiting task it can reach (if one
  waits), is taken off for it when that frees a charger the critical AGV gets (queue order among
  those without one; one AGV taken off per critical AGV while it queues). The one taken off goes
  to work: it neither queues again at once nor becomes critical, so the two do not take turns.
  Not while more AGVs queue than there are chargers: the fleet is short of charge, and a swap
  would only move the shortage from one AGV to another at the cost of the exchange.
  A critical AGV takes a free charger it is predicted to reach at all, within the margin or not.
* **Checked again on the way** (:meth:`~agvfleet.range_check.RangeGuard.still_fits`): after an arc to the pickup that
  took more than ``RECHECK_SURPRISE`` (1.5) times its predicted charge (a pack more worn than the
  L1 believed shows itself on the first arcs), or while the slack over the reserve at the last
  check is below the task's need then, the range check runs again on the updated estimates; a
  task that fits no more (a ``range`` event) goes back to the queue (``task_returned``; a task
  pinned to the AGV waits there for it), its AGV stops at its next node and charges first when
  a charge would make the task fit.
* **Traffic** (``pibt``): an AGV bound for its charger inside its reserve (as a critical one)
  ranks above all traffic (:mod:`agvfleet.traffic.pibt`); an idle AGV on a dead end that another
  AGV is bound for (a charger it was taken off for that one, a dead-end port) drives out at once,
  into the loop on a one-way loop (:func:`agvfleet.traffic.giveway.clear_dead_end`,
  :func:`~agvfleet.traffic.giveway.leave_dead_end`).

Records: ``charge_queue`` events (an AGV joins the queue), ``charge_start`` with the queue
wait, ``charge_end``; ``range`` events (an AGV passed over for a task, and why);
``halt`` events say the SoC the L1 believed.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable

from agvfleet.domain import AgvState, Report, WakeReason

if TYPE_CHECKING:  # pragma: no cover
    from agvfleet.coordinator import Coordinator

__all__ = ["ChargerDispatch", "ReserveSwap", "UNPLUG_GAIN"]

IDLE = AgvState.IDLE

#: The pending tasks (oldest first) looked at for charging AGVs to be taken off their charger for
#: (``charge_enough``): bounded, as dispatch is. Each AGV is asked about the next of them only, as
#: dispatch would ask it first (a task it failed there would send it back to charge).
UNPLUG_LOOKS = 8
#: A charging AGV is taken off only after it has gained this much charge (SoC) on the charger,
#: and for a task only with this much more than its range needs: no sessions of no length, no
#: taking it off for a task its next report would not fit by a rounding.
UNPLUG_GAIN = 0.02
class ChargerDispatch:
    """Who charges where: the chargers' reservations and their first-come first-served queue
    (the rules in the module docstring), for one coordinator.

    Attributes
    ----------
    holder, of : dict
        charger -> the AGV it is reserved for, and AGV -> its reserved charger.
    waiters : dict[agv_id, Report]
        The AGVs queued for a charger, in arrival order.
    charge_first : set
        AGVs that failed a range check a charge would fix; ``to_wake``: those marked since
        the last dispatch (woken once); ``charge_target``: the SoC their detour stops at.
    sessions : list[(agv, charger, queue wait s, reserved at s)]
        Every reservation; ``queue_wait_s``: per AGV, how long it queued for its last one.
    stranded : int
        AGVs not sent to a charger they could not reach (``stranded`` events).
    """

    def __init__(self, coordinator: "Coordinator") -> None:
        self.c = coordinator
        self.charge_first: set[str] = set()
        self.to_wake: set[str] = set()
        self.charge_target: dict[str, float] = {}
        self._queued_s: dict[str, float] = {}  # agv -> when it joined the charger queue
        self.sessions: list[tuple[str, str, float, float]] = []
        self.queue_wait_s: dict[str, float] = {}
        self.stranded = 0
        self.holder: dict[str, str] = {}
        self.of: dict[str, str] = {}
        self.waiters: dict[str, Report] = {}
        self._rate: dict[str, float] = {}  # agv -> its type's rated charger rate, SoC per s
        self._stop_at: dict[str, float] = {}  # agv -> the SoC its charger was set to stop at
        self._unplugged: set[str] = set()  # taken off their charger, not yet idle
        self._opportunity: set[str] = set()  # charging by opportunity (idle_charge_below)
        self.swap = ReserveSwap(self)

    def register(self, agv_id: str, charge_c_rate: float) -> None:
        """An AGV whose type's charger adds ``charge_c_rate`` C (its rated capacity per hour)."""
        self._rate[agv_id] = charge_c_rate / 3600.0

    def rate(self, agv_id: str) -> float:
        """The AGV's type's rated charger rate, SoC per s."""
        return self._rate.get(agv_id, 0.0)

    def believed_soc(self, r: Report, now_s: float) -> float:
        """The SoC the L1 believes a charging AGV (last report ``r``, at the start of its charge)
        has at ``now_s``: its rated charger rate since, up to its stop."""
        stop = self._stop_at.get(r.agv_id, self.c.config.charge_to)
        return min(stop, max(r.soc, r.soc + self._rate.get(r.agv_id, 0.0) * (now_s - r.time_s)))

    def enough_soc(self, agv_id: str) -> float | None:
        """The SoC at which the AGV, charging, is sufficiently charged: ``charge_enough``, else
        ``charge_below`` for a charge by opportunity (None: it charges to its stop)."""
        enough = self.c.config.charge_enough
        if enough is None and agv_id in self._opportunity:
            return self.c.config.charge_below
        return enough

    def plugged(self, r: Report) -> None:
        """``r`` (charging) began to charge: look again when it is believed sufficiently charged
        (:meth:`enough_soc`)."""
        enough, rate = self.enough_soc(r.agv_id), self._rate.get(r.agv_id, 0.0)
        if enough is None or rate <= 0.0 or self._stop_at.get(r.agv_id, self.c.config.charge_to) <= enough:
            return
        env = self.c.model.env
        env.timeout(max(enough - r.soc, UNPLUG_GAIN) / rate + 1e-6).callbacks.append(lambda _: self.unplug_due())

    def unplug_due(self) -> None:
        """Take charging AGVs believed sufficiently charged (:meth:`enough_soc`) off their
        charger when another AGV queues for one, or a pending task no idle AGV took fits them;
        and, whatever ``charge_enough``, for a queued AGV inside its reserve (:class:`ReserveSwap`)."""
        c = self.c
        critical = self.swap.critical() if self.of else []
        if not self.of or (c.config.charge_enough is None and not self._opportunity and not critical):
            return
        now = c.model.env.now
        tasks = None  # the pending tasks that could be given now, found when needed
        works: dict[str, bool] = {}  # queued AGV -> it would take one of them (asked once per pass)

        def would_work(q: Report) -> bool:
            if q.agv_id not in works:
                works[q.agv_id] = self._would_work(q, tasks)
            return works[q.agv_id]

        for agv_id in list(self.of):
            r = c.reports[agv_id]
            if r.state != AgvState.CHARGING or agv_id in self._unplugged:
                continue
            soc, enough = self.believed_soc(r, now), self.enough_soc(agv_id)
            if tasks is None:
                tasks = [t for t in c.dispatcher.givable(c.pending[:UNPLUG_LOOKS]) if t.pinned_agv is None]
            if enough is None or soc < enough - 1e-9 or soc - r.soc < UNPLUG_GAIN - 1e-9:
                why = self.swap.why(agv_id, r, soc, critical, would_work, tasks) if critical else None
            elif needier := [w for w, q in self.waiters.items() if w != agv_id and q.soc < enough
                             and self._can_take(q, self.of[agv_id]) and not would_work(q)
                             and not self._served(q, would_work)]:
                # (only one below the level: two above it would take turns for ever)
                why = f"{needier[0]} queues for a charger below {enough} (believed soc {soc:.4f})"
            else:
                why = None
                task, fits = c.range.next_task(r, soc, tasks)
                if fits:
                    tasks.remove(task)
                    works.clear()  # (one fewer task to take)
                    why = f"{task.task_id} waits (believed soc {soc:.4f})"
            if why is not None:
                self._unplugged.add(agv_id)
                c.links[agv_id].unplug(why)

    def _unplug_soon(self) -> None:
        """:meth:`unplug_due` once the AGV that just queued is done deciding (at this instant, after
        its report): it may yet take a task over from another AGV, and need no charger freed."""
        if self.of and (self.c.config.charge_enough is not None or self._opportunity or self.swap.critical()):
            self.c.model.env.timeout(0.0).callbacks.append(lambda _: self.unplug_due())

    def _served(self, waiter: Report, would_work: Callable[[Report], bool]) -> bool:
        """A charger free, or being freed (its AGV taken off), is left for the queued AGV by those
        queued before it (but those that ``would_work`` instead), and it can take it."""
        usable = self.c.refusals.charger_usable
        free = [c for c in self.c.model.floor.chargers
                if (c not in self.holder or self.holder[c] in self._unplugged) and usable(c)]
        left = self._left_by_those_ahead(waiter.agv_id, free, would_work)
        return any(self._can_take(waiter, c) for c in left)

    def _would_work(self, waiter: Report, tasks: list) -> bool:
        """The AGV queued to charge first (not low) fits one of ``tasks`` as it is: it would take
        that, not a charger freed for it."""
        if waiter.agv_id not in self.charge_first or waiter.node is None:
            return False
        c, reserve = self.c, self.c.config.reserve_soc
        return any(c.dispatcher.reachable(t, waiter) and
                   waiter.soc - c.range.need_soc(waiter, t.pickup, t.dropoff, t.load) >= reserve for t in tasks)

    def took_task(self, agv_id: str) -> None:
        """An AGV queued to charge first took a task that fits meanwhile: it charges no more."""
        if agv_id in self.charge_first:
            self.charge_first.discard(agv_id)
            self.charge_target.pop(agv_id, None)
            self.waiters.pop(agv_id, None)
            self._queued_s.pop(agv_id, None)

    def needs_charge(self, agv: Report) -> bool:
        """Below ``charge_below`` by the AGV's last report (the L1 does not read batteries), or
        it failed a range check that a charge would fix."""
        return self.c.has_chargers and (agv.soc < self.c.config.charge_below or (
            agv.agv_id in self.charge_first and agv.agv_id not in self.waiters))

    def go_charge(self, r: Report) -> bool:
        """Send ``r`` to a charger (True), or queue it for one; an AGV that cannot reach any
        charger on its predicted charge is not sent (``stranded``)."""
        if not self.c.range.can_reach_charger(r):
            if r.agv_id not in self._queued_s:
                self._queued_s[r.agv_id] = math.inf  # noted once
                self.stranded += 1
                self.c.model.record_event("stranded", None, r.node,
                                          f"{r.agv_id}: soc {r.soc:.4f} cannot reach a charger; not sent")
            self.waiters.pop(r.agv_id, None)  # (it holds no place in the queue before others)
            return False
        charger = self.reserve(r)
        if charger is not None:
            target = self.charge_target.pop(r.agv_id, None)
            stop_at = target if target is not None and r.soc >= self.c.config.charge_below else self.c.config.charge_to
            self._stop_at[r.agv_id] = stop_at
            self.c.links[r.agv_id].send_to_charger(charger, stop_at)
            return True
        self.c.links[r.agv_id].wait_for_charger()
        return False

    def charge_when_idle(self, agv: Report) -> bool:
        """After ``dispatch`` left ``agv`` without a task: charge first (a failed range check),
        or opportunity charging below ``idle_charge_below`` when a charger is free and no
        task waits. True when it was sent to a charger."""
        if not self.c.has_chargers or agv.node is None or agv.agv_id in self.of:
            return False
        cfg = self.c.config
        opportunity = (agv.soc < cfg.idle_charge_below and cfg.idle_charge_below > cfg.charge_below
                       and not self.c.pending and len(self.holder) < len(self.c.model.floor.chargers)
                       and not self.waiters)
        if agv.agv_id not in self.charge_first and not opportunity:
            return False
        if self.go_charge(agv):
            self.c.idle.pop(agv.agv_id, None)
            if agv.agv_id not in self.charge_first:
                self._opportunity.add(agv.agv_id)
            return True
        if agv.agv_id not in self.charge_first:  # opportunity only: no queueing for it
            self.waiters.pop(agv.agv_id, None)
            self._queued_s.pop(agv.agv_id, None)
        return False

    def reserve(self, agv: Report) -> str | None:
        """The nearest free charger for ``agv`` (reserved), or None (then it waits for one, in
        a first-come first-served queue: a free charger goes to the AGVs queued before it)."""
        held = self.of.get(agv.agv_id)
        if held is not None:
            return held
        usable = self.c.refusals.charger_usable
        free = [c for c in self.c.model.floor.chargers if c not in self.holder and usable(c)]
        if self.waiters and agv.agv_id != next(iter(self.waiters)):
            free = self._left_by_those_ahead(agv.agv_id, free)
        best, best_cost = None, (True, math.inf)
        fallback, fallback_cost = None, math.inf  # free, reachable, but not with the margin
        holder_id = self.c.model.traffic_rule.holder_id
        for charger in free:
            holder = holder_id(charger)
            if holder is not None and holder != agv.agv_id and self.c.reports[holder].state != IDLE:
                continue
            try:
                cost, nodes = self.c.planner.path(agv.agv_id, agv.node, charger)
            except ValueError:
                continue
            need = self.c.energy.path_soc(agv.agv_id, nodes) if self.c.range.enabled else 0.0
            if self.c.range.enabled and not self._within_margin(agv, need):
                if cost < fallback_cost and need <= agv.soc:
                    fallback, fallback_cost = charger, cost
                continue  # range-aware: not a free charger it might not reach (it queues for a nearer one)
            if (key := _charger_rank(holder, agv.agv_id, cost)) < best_cost:
                best, best_cost = charger, key
        if best is None and fallback is not None and (agv.soc < self.c.config.reserve_soc
                                                      or not self._any_within_margin(agv)):
            best = fallback  # no charger is within the margin, or it is in its reserve: waiting would only drain it
        now = self.c.model.env.now
        if best is None:
            if agv.agv_id not in self.waiters:
                self._queued_s[agv.agv_id] = now
                self.c.model.record_event("charge_queue", None, agv.node,
                                          f"{agv.agv_id} waits for a charger ({len(self.waiters)} ahead)")
            self.waiters[agv.agv_id] = agv
            self._unplug_soon()  # (one charging may be charged enough to make room)
            return None
        self.waiters.pop(agv.agv_id, None)
        since = self._queued_s.pop(agv.agv_id, now)
        waited = now - since if math.isfinite(since) else 0.0
        self.sessions.append((agv.agv_id, best, waited, now))
        self.queue_wait_s[agv.agv_id] = waited
        self.c.idle.pop(agv.agv_id, None)
        self.holder[best] = agv.agv_id
        self.of[agv.agv_id] = best
        return best

    def _left_by_those_ahead(self, agv_id: str, free: list[str],
                             passes: Callable[[Report], bool] | None = None) -> list[str]:
        """The free chargers the AGVs queued before ``agv_id`` leave it: in queue order each claims the
        one it can take (:meth:`_can_take`) that :meth:`reserve` ranks first, but those ``passes`` says
        will not (an AGV taken off for a queued one does not take it back; one near a charger holds back no other)."""
        free, stands = list(free), self.c.model.traffic_rule.holder_id
        for waiter_id, waiter in self.waiters.items():
            if waiter_id == agv_id or not free:
                break
            if passes is not None and passes(waiter):
                continue
            takes = [charger for charger in free if self._can_take(waiter, charger)]
            if takes:  # (as reserve() ranks them)
                free.remove(min(takes, key=lambda ch: _charger_rank(
                    stands(ch), waiter_id, self.c.planner.path(waiter_id, waiter.node, ch)[0])))
        return free

    def _within_margin(self, agv: Report, need_soc: float) -> bool:
        """``agv`` would arrive with half the reserve left (or half its charge) after ``need_soc``."""
        return need_soc <= agv.soc - 0.5 * min(self.c.config.reserve_soc, agv.soc)

    def _can_take(self, agv: Report, charger: str) -> bool:
        """``agv`` would take ``charger`` once free: it is predicted to reach it within the margin."""
        if agv.node is None:
            return False
        try:
            _, nodes = self.c.planner.path(agv.agv_id, agv.node, charger)
        except ValueError:
            return False
        return not self.c.range.enabled or self._within_margin(agv, self.c.energy.path_soc(agv.agv_id, nodes))

    def _any_within_margin(self, agv: Report) -> bool:
        """Some usable charger, free or held, is within the margin of :meth:`_within_margin`."""
        usable = self.c.refusals.charger_usable
        return any(usable(charger) and self._can_take(agv, charger) for charger in self.c.model.floor.chargers)

    def release(self, agv_id: str) -> None:
        """The AGV is done with (or never reached) its charger: the waiters look again."""
        charger = self.of.pop(agv_id, None)
        self._unplugged.discard(agv_id)
        self._opportunity.discard(agv_id)
        if charger is not None:
            self.holder.pop(charger, None)
        for waiter in list(self.waiters):
            self.c.links[waiter].wake(WakeReason.CHARGER)  # each looks again; the head of the queue wins

    def chargers_back(self) -> None:
        """A charger is believed usable again: AGVs waiting for one look again."""
        for waiter in list(self.waiters):
            self.c.links[waiter].wake(WakeReason.CHARGER)

    def wake_charge_first(self) -> None:
        """Idle AGVs that failed a range check a charge would fix: wake them (each asks for a
        charger on its next round; the one reporting now is sent by ``agv_idle``)."""
        woken, self.to_wake = sorted(self.to_wake), set()
        for agv_id in woken:
            if agv_id in self.c.idle and agv_id not in self.c.assigned and agv_id not in self.of:
                self.c.links[agv_id].wake(WakeReason.CHARGE)


def _charger_rank(holder_id: str | None, agv_id: str, cost_s: float) -> tuple[bool, float]:
    """How a free charger ranks for ``agv_id`` (lower first): one no other AGV stands on first --
    an idle AGV pushed off its charger drives, and drains, for the one that takes it -- then by
    the believed time there (``cost_s``)."""
    return holder_id not in (None, agv_id), cost_s


class ReserveSwap:
    """A charging AGV gives its charger up to a queued one inside its reserve (the rule in the
    module docstring), for one :class:`ChargerDispatch`: which queued AGVs are critical, and why
    (or whether) a charging AGV leaves for one."""

    def __init__(self, dispatch: ChargerDispatch) -> None:
        self.d = dispatch
        self._look_due: set[str] = set()  # charging AGVs with a look due when they may leave
        self._freed_for: dict[str, str] = {}  # critical AGV -> the AGV taken off a charger for it

    def critical(self) -> list[Report]:
        """The queued AGVs into their reserve (:meth:`~agvfleet.range_check.RangeGuard.inside_reserve`), in queue order:
        every push while they wait drains them toward a halt."""
        waiters = self.d.waiters
        for gone in [q for q in self._freed_for if q not in waiters]:
            del self._freed_for[gone]  # (out of the queue: its episode is over)
        return [q for q in waiters.values() if q.node is not None and self.d.c.range.inside_reserve(q)]

    def why(self, agv_id: str, r: Report, soc: float, critical: list[Report],
            would_work: Callable[[Report], bool], tasks: list) -> str | None:
        """Why the charging ``agv_id`` (last report ``r``, believed at ``soc``) leaves its charger
        for one of the ``critical`` queued AGVs, or None. It leaves when

        * it is believed ``UNPLUG_GAIN`` above both ``charge_below`` and ``reserve_soc`` and has
          gained ``UNPLUG_GAIN`` on the charger (below that a look is due when it is believed there),
        * its range fits the first of the waiting ``tasks`` it can reach (with ``UNPLUG_GAIN`` to
          spare), if one waits: it goes to work, not back to the queue -- else the two would
          take turns on the charger in sessions of a few hundredths,
        * and freeing its charger gives one to a critical AGV that has none, and for which no
          other AGV has been taken off a charger already (one per critical AGV while it queues);

        never while more AGVs queue than there are chargers (a swap would only move the shortage)."""
        d = self.d
        cfg = d.c.config
        if len(d.waiters) > len(d.c.model.floor.chargers):
            return None  # more AGVs queue than there are chargers: a swap only moves the shortage
        lap = d.c.range.round_soc(agv_id, d.of[agv_id]) if d.c.range.enabled else 0.0
        level = max(cfg.charge_below, cfg.reserve_soc + lap) + UNPLUG_GAIN  # (not critical itself)
        if soc < level - 1e-9 or soc - r.soc < UNPLUG_GAIN - 1e-9:
            rate = d._rate.get(agv_id, 0.0)
            if rate > 0.0 and agv_id not in self._look_due:
                self._look_due.add(agv_id)
                wake_s = max(level - soc, UNPLUG_GAIN - (soc - r.soc)) / rate + 1e-6
                d.c.model.env.timeout(wake_s).callbacks.append(lambda _: self._look_again(agv_id))
            return None
        task, fits = d.c.range.next_task(r, soc, tasks)
        if task is not None and not fits:
            return None
        unserved = [q for q in critical if q.agv_id != agv_id and q.agv_id not in self._freed_for
                    and not d._served(q, would_work)]
        if not unserved:
            return None
        d._unplugged.add(agv_id)  # (tentatively: its charger counts as being freed)
        served = next((q for q in unserved if d._served(q, would_work)), None)
        d._unplugged.discard(agv_id)
        if served is None:
            return None
        self._freed_for[served.agv_id] = agv_id
        return (f"{served.agv_id} queues for a charger in its reserve (soc {served.soc:.4f}, less a round "
                f"in front of its charger, < reserve_soc {cfg.reserve_soc}; believed soc {soc:.4f})")

    def _look_again(self, agv_id: str) -> None:
        self._look_due.discard(agv_id)
        self.d.unplug_due()
