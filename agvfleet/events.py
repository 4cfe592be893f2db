"""A floor that changes: the scenario's ``events`` and ``faults``, as the ground truth applies them.

This module is part of the ground truth, beside :mod:`agvfleet.physics`: it knows when an
arc is slow, closed or resurfaced, when an AGV breaks down and when a charger is out. The
L1 controller never imports it (``tests/test_domain.py`` holds that for physics and this
module alike); the coordinator learns of an event only from what the AGVs report -- the
times they observe, an arc they found closed, a fault, a charger that did not charge.

Event kinds (times in simulated s; every event ``at`` its start):

``slow``  ``{at, until, arcs | region, extra_s | factor}``
    An obstacle or slow zone (people, a pallet in the aisle: the paper's ``o``). A drive
    that *starts* on one of the arcs in ``[at, until)`` takes ``extra_s`` seconds more
    (waiting, at idle current), or ``factor`` times its motion time (the extra
    ``(factor - 1) x`` the expected motion time, also at idle current: the AGV creeps).
``surface``  ``{at, arcs | region, surface}``
    The floor condition (the paper's ``f``): from ``at`` on, the arcs' friction factor is
    ``surface`` (a spill, a freshly cleaned or worn floor). Permanent; a later ``surface``
    event on the same arc wins.
``close``  ``{at, until, arcs}``
    A blocked aisle. An AGV granted the arc in ``[at, until)`` finds out at its tail
    (``REFUSE_S`` seconds of looking), does not drive it, and reports it refused.
``breakdown``  ``{at, agv, repair_s}``
    The AGV stops at the first node it stands on from ``at`` (at once when it stands or
    waits; at the head of the arc it drives; after the loading, unloading or charging it
    is doing), blocks that node for ``repair_s`` and reports the fault; its task goes
    back to the coordinator.
``charger_out``  ``{at, until, charger}``
    The charger delivers no current in ``[at, until)``: an AGV that starts charging there
    finds out after ``CHARGER_CHECK_S`` and reports it.

``faults: {mtbf_h, mttr_s}``: random breakdowns of every AGV, exponential times between
failures (mean ``mtbf_h`` hours of operation) and exponential repair times (mean
``mttr_s``), drawn from one child generator per AGV spawned from the model's seeded
generator (so the same seed gives every policy the same faults).

A ``region`` is a name -- the arcs whose ``region`` attribute is that name -- or a box
``{x: [x_min, x_max], y: [y_min, y_max]}`` in cm: the arcs with both ends inside it.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

__all__ = ["EventKind", "EVENT_KINDS", "EventSpec", "FaultSpec", "FloorEvents", "ArcNow", "REFUSE_S", "CHARGER_CHECK_S"]


class EventKind(StrEnum):
    """The kinds of scenario event (module docstring), written as such in a scenario file."""

    SLOW = "slow"
    SURFACE = "surface"
    CLOSE = "close"
    BREAKDOWN = "breakdown"
    CHARGER_OUT = "charger_out"


#: The event kinds a scenario may name, in the order the docs list them.
EVENT_KINDS = tuple(EventKind)

#: Seconds an AGV spends at the tail of a closed arc before it knows it cannot pass.
REFUSE_S = 5.0
#: Seconds an AGV on a dead charger waits for current before it reports the charger out.
CHARGER_CHECK_S = 10.0


@dataclass(frozen=True)
class EventSpec:
    """One validated scenario event (see the module docstring); ``arcs`` resolved from a region.

    ``spec`` is the entry as the scenario file gave it (written back by ``Scenario.to_dict``).
    """

    kind: str
    at_s: float
    until_s: float = math.inf
    arcs: tuple[tuple[str, str], ...] = ()
    extra_s: float = 0.0
    factor: float = 1.0
    surface: float | None = None
    agv: str | None = None
    repair_s: float = 0.0
    charger: str | None = None
    spec: dict = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class FaultSpec:
    """Random breakdowns: mean time between failures (h) and mean time to repair (s)."""

    mtbf_h: float
    mttr_s: float


@dataclass(frozen=True, slots=True)
class ArcNow:
    """What an arc is like for a drive starting now (the truth)."""

    surface: float
    extra_s: float
    factor: float
    closed: bool


class FloorEvents:
    """The events of one run, as the truth: what an arc, a charger is like at a time.

    Parameters
    ----------
    events : sequence of EventSpec
        The scenario's events.
    surfaces : dict[(u, v), float]
        Every arc's friction factor at the start (the floor's).
    """

    def __init__(self, events: tuple[EventSpec, ...] | list[EventSpec], surfaces: dict[tuple[str, str], float]):
        self.events = tuple(events)
        self._surface0 = surfaces
        self._slow: dict[tuple[str, str], list[EventSpec]] = {}
        self._close: dict[tuple[str, str], list[tuple[float, float]]] = {}
        self._surf: dict[tuple[str, str], tuple[list[float], list[float]]] = {}
        self._charger: dict[str, list[tuple[float, float]]] = {}
        for e in sorted(self.events, key=lambda e: e.at_s):  # stable: file order among equal times
            for arc in e.arcs:
                if e.kind == EventKind.SLOW:
                    self._slow.setdefault(arc, []).append(e)
                elif e.kind == EventKind.CLOSE:
                    self._close.setdefault(arc, []).append((e.at_s, e.until_s))
                elif e.kind == EventKind.SURFACE:
                    times, values = self._surf.setdefault(arc, ([], []))
                    times.append(e.at_s)
                    values.append(float(e.surface))
            if e.kind == EventKind.CHARGER_OUT:
                self._charger.setdefault(e.charger, []).append((e.at_s, e.until_s))
        self.breakdowns = tuple(e for e in self.events if e.kind == EventKind.BREAKDOWN)

    def arc_now(self, u: str, v: str, now_s: float) -> ArcNow:
        """The arc ``u -> v`` for a drive starting at ``now_s``."""
        arc = (u, v)
        surface = self._surface0[arc]
        hit = self._surf.get(arc)
        if hit is not None:
            k = bisect.bisect_right(hit[0], now_s)
            if k:
                surface = hit[1][k - 1]
        extra, factor = 0.0, 1.0
        for e in self._slow.get(arc, ()):
            if e.at_s <= now_s < e.until_s:
                extra += e.extra_s
                factor *= e.factor
        closed = any(a <= now_s < b for a, b in self._close.get(arc, ()))
        return ArcNow(surface, extra, factor, closed)

    def charger_out(self, charger: str, now_s: float) -> bool:
        """True when ``charger`` delivers no current at ``now_s``."""
        return any(a <= now_s < b for a, b in self._charger.get(charger, ()))

    def closed_during(self, u: str, v: str, start_s: float, end_s: float) -> bool:
        """True when the arc was closed at some time in ``[start_s, end_s)`` (for checks)."""
        return any(a < end_s and start_s < b for a, b in self._close.get((u, v), ()))


def obstacle_s(physics: Any, vehicle: Any, length_cm: float, now: ArcNow, load: float) -> float:
    """The extra seconds (at idle current) a drive spends on ``now``'s slow zones: ``extra_s``
    plus ``(factor - 1)`` times the expected motion time (the physics' own)."""
    extra = now.extra_s
    if now.factor != 1.0:
        motion = physics.expected_traversal_s(vehicle, length_cm, now.surface, load) - physics.params.overhead_s
        if math.isfinite(motion) and motion > 0.0:
            extra += (now.factor - 1.0) * motion
    return extra


def fault_times(rng: np.random.Generator, faults: FaultSpec, horizon_s: float) -> list[tuple[float, float]]:
    """One AGV's random breakdowns before ``horizon_s``: (at_s, repair_s) pairs, the repair
    counted from the breakdown (the next failure is drawn from the end of the repair)."""
    out: list[tuple[float, float]] = []
    t = 0.0
    mtbf_s = faults.mtbf_h * 3600.0
    while len(out) < 10_000:
        t += float(rng.exponential(mtbf_s))
        if t >= horizon_s:
            break
        repair = float(rng.exponential(faults.mttr_s))
        out.append((t, repair))
        t += repair
    return out


def start_events(model: Any, events: tuple[EventSpec, ...], faults: FaultSpec | None,
                 horizon_s: float) -> FloorEvents:
    """The run's :class:`FloorEvents`, with a process per AGV that breaks it down at its
    breakdown times (the scenario's, and random ones from ``faults``: one child generator
    per AGV, in id order, spawned from the model's seeded generator)."""
    surfaces = {arc: surface for arc, (_length, surface) in model.arc_data.items()}
    floor_events = FloorEvents(events, surfaces)
    due: dict[str, list[tuple[float, float]]] = {}
    for e in floor_events.breakdowns:
        due.setdefault(e.agv, []).append((e.at_s, e.repair_s))
    if faults is not None:
        ids = sorted(model.agvs)
        for agv_id, rng in zip(ids, model.rng.spawn(len(ids))):
            due.setdefault(agv_id, []).extend(fault_times(rng, faults, horizon_s))
    for agv_id in sorted(due):
        model.env.process(_breakdowns(model, model.agvs[agv_id], sorted(due[agv_id])))
    return floor_events


def _breakdowns(model: Any, agv: Any, due: list[tuple[float, float]]):
    env = model.env
    for at_s, repair_s in due:
        if at_s > env.now:
            yield env.timeout(at_s - env.now)
        if not agv.break_down(repair_s):
            model.record_event("fault_ignored", agv, agv.node or "", f"already {agv.state}: repair {repair_s:.1f} s")
