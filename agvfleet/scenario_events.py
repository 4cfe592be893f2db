"""The scenario's ``events:`` list and ``faults:`` mapping: schema and checks against the floor.

Kinds and their fields are in :mod:`agvfleet.events`. Every problem is a
:class:`agvfleet.scenario_config.ScenarioError` naming the entry and its field, e.g.
``events[2].until: must be > at (900.0), got 600``.

>>> from agvfleet.scenario import parse_scenario
>>> base = {"name": "x", "floor": {"layout": "paper-map"}, "fleet": [{"id": "A", "at": "J1"}]}
>>> s = parse_scenario({**base, "events": [{"kind": "close", "at": 10, "until": 60, "arcs": [["P24", "J1"]]}]}, "x.yaml")
>>> s.events[0].arcs
(('P24', 'J1'),)
>>> parse_scenario({**base, "events": [{"kind": "close", "at": 10, "until": 5, "arcs": [["P24", "J1"]]}]}, "x.yaml")
Traceback (most recent call last):
...
agvfleet.scenario_config.ScenarioError: x.yaml: events[0].until: must be > at (10.0), got 5.0
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import Field

from agvfleet.events import EVENT_KINDS, EventSpec, FaultSpec
from agvfleet.floor import ShopFloor, show_value
from agvfleet.scenario_config import MAX_TIME_S, ScenarioError, plain
from agvfleet.scenario_schema import Id, StrictModel, validate

__all__ = ["parse_events", "parse_faults"]

#: an arc [FROM, TO]
Arc = Annotated[list[Id], Field(min_length=2, max_length=2)]
Pair = Annotated[list[float], Field(min_length=2, max_length=2)]


class _SlowModel(StrictModel):
    kind: Literal["slow"]
    at: float = Field(ge=0.0, le=MAX_TIME_S)
    until: float = Field(gt=0.0, le=MAX_TIME_S)
    arcs: list[Arc] | None = None
    region: str | dict[str, Any] | None = None
    extra_s: float | None = Field(None, gt=0.0, le=MAX_TIME_S)
    factor: float | None = Field(None, gt=1.0, le=1000.0)


class _SurfaceModel(StrictModel):
    kind: Literal["surface"]
    at: float = Field(ge=0.0, le=MAX_TIME_S)
    arcs: list[Arc] | None = None
    region: str | dict[str, Any] | None = None
    surface: float = Field(gt=0.0, le=100.0)


class _CloseModel(StrictModel):
    kind: Literal["close"]
    at: float = Field(ge=0.0, le=MAX_TIME_S)
    until: float = Field(gt=0.0, le=MAX_TIME_S)
    arcs: list[Arc] = Field(min_length=1)


class _BreakdownModel(StrictModel):
    kind: Literal["breakdown"]
    at: float = Field(ge=0.0, le=MAX_TIME_S)
    agv: Id
    repair_s: float = Field(gt=0.0, le=MAX_TIME_S)


class _ChargerOutModel(StrictModel):
    kind: Literal["charger_out"]
    at: float = Field(ge=0.0, le=MAX_TIME_S)
    until: float = Field(gt=0.0, le=MAX_TIME_S)
    charger: Id


class _FaultsModel(StrictModel):
    mtbf_h: float = Field(gt=0.0, le=1e6)
    mttr_s: float = Field(gt=0.0, le=MAX_TIME_S)


class _BoxModel(StrictModel):
    x: Pair
    y: Pair


_MODELS = {"slow": _SlowModel, "surface": _SurfaceModel, "close": _CloseModel,
           "breakdown": _BreakdownModel, "charger_out": _ChargerOutModel}
assert tuple(_MODELS) == EVENT_KINDS


def parse_events(raw: Any, floor: ShopFloor, vehicle_ids: list[str], traffic: str,
                 source: str) -> tuple[EventSpec, ...]:
    """Validate the ``events:`` list against the floor and fleet (None or [] -> no events)."""
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise ScenarioError(source, "events", f"must be a list of events, got {show_value(raw)}")
    out = []
    for k, entry in enumerate(raw):
        where = f"events[{k}]"
        if not isinstance(entry, dict):
            raise ScenarioError(source, where, f"must be a mapping with a kind, got {show_value(entry)}")
        kind = entry.get("kind")
        if not isinstance(kind, str) or kind not in _MODELS:  # (a list or a mapping is no kind, nor hashable)
            raise ScenarioError(source, f"{where}.kind",
                                f"must be one of {', '.join(EVENT_KINDS)}, got {show_value(kind)}")
        m = validate(_MODELS[kind], entry, source, where)
        out.append(_check(m, floor, vehicle_ids, traffic, source, where, plain(entry)))
    return tuple(out)


def parse_faults(raw: Any, traffic: str, source: str) -> FaultSpec | None:
    """Validate ``faults: {mtbf_h, mttr_s}`` (None -> no random faults)."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise ScenarioError(source, "faults", f"must be a mapping {{mtbf_h, mttr_s}}, got {show_value(raw)}")
    m = validate(_FaultsModel, raw, source, "faults")
    _need_pibt(traffic, source, "faults", "random breakdowns")
    return FaultSpec(float(m.mtbf_h), float(m.mttr_s))


def _need_pibt(traffic: str, source: str, where: str, what: str) -> None:
    if traffic != "pibt":
        raise ScenarioError(source, where, f"{what} need coordinator.traffic: pibt (the {traffic!r} rule does not "
                                           "route around them)")


def _check(m: Any, floor: ShopFloor, vehicle_ids: list[str], traffic: str, source: str, where: str,
           spec: dict) -> EventSpec:
    at = float(m.at)
    until = float(getattr(m, "until", math.inf))
    if until <= at:
        raise ScenarioError(source, f"{where}.until", f"must be > at ({at}), got {show_value(m.until)}")
    kind = m.kind
    if kind in ("slow", "surface"):
        if (m.arcs is None) == (m.region is None):
            raise ScenarioError(source, where, "give either arcs or region (one of them)")
        arcs = _arcs(m.arcs, floor, source, where) if m.arcs is not None else _region(m.region, floor, source, where)
        if kind == "surface":
            return EventSpec(kind, at, arcs=arcs, surface=float(m.surface), spec=spec)
        if (m.extra_s is None) == (m.factor is None):
            raise ScenarioError(source, where, "give either extra_s or factor (one of them)")
        return EventSpec(kind, at, until, arcs=arcs, extra_s=float(m.extra_s or 0.0),
                         factor=float(m.factor or 1.0), spec=spec)
    if kind == "close":
        _need_pibt(traffic, source, f"{where}.kind", "closures")
        return EventSpec(kind, at, until, arcs=_arcs(m.arcs, floor, source, where), spec=spec)
    if kind == "breakdown":
        _need_pibt(traffic, source, f"{where}.kind", "breakdowns")
        if m.agv not in vehicle_ids:
            raise ScenarioError(source, f"{where}.agv", f"unknown AGV {m.agv!r} (the fleet has "
                                                        f"{', '.join(vehicle_ids[:8])}{' ...' if len(vehicle_ids) > 8 else ''})")
        return EventSpec(kind, at, agv=m.agv, repair_s=float(m.repair_s), spec=spec)
    if m.charger not in floor.chargers:
        known = ", ".join(floor.chargers) or "none"
        raise ScenarioError(source, f"{where}.charger", f"{m.charger!r} is not a charger of the floor (chargers: {known})")
    return EventSpec(kind, at, until, charger=m.charger, spec=spec)


def _arcs(arcs: list[list[str]], floor: ShopFloor, source: str, where: str) -> tuple[tuple[str, str], ...]:
    g = floor.graph
    if not arcs:
        raise ScenarioError(source, f"{where}.arcs", "must name at least one arc [FROM, TO]")
    for j, (u, v) in enumerate(arcs):
        if not g.has_edge(u, v):
            raise ScenarioError(source, f"{where}.arcs[{j}]", f"no arc {u} -> {v} on the floor")
    return tuple(dict.fromkeys((u, v) for u, v in arcs))


def _region(region: str | dict, floor: ShopFloor, source: str, where: str) -> tuple[tuple[str, str], ...]:
    """A region: a name (arcs with that ``region`` attribute) or a box {x: [lo, hi], y: [lo, hi]} in cm."""
    g = floor.graph
    if isinstance(region, str):
        arcs = tuple((u, v) for u, v, d in g.edges(data=True) if d.get("region") == region)
        if not arcs:
            names = sorted({str(d["region"]) for _, _, d in g.edges(data=True) if d.get("region") is not None})
            raise ScenarioError(source, f"{where}.region", f"no arc has region {region!r} (regions: "
                                                           f"{', '.join(names) or 'none'})")
        return arcs
    box = validate(_BoxModel, region, source, f"{where}.region")
    (x0, x1), (y0, y1) = box.x, box.y
    if x0 > x1 or y0 > y1:
        raise ScenarioError(source, f"{where}.region", "a box needs x: [min, max] and y: [min, max] with min <= max")

    def inside(n: str) -> bool:
        x, y = floor.position(n)
        return x0 <= x <= x1 and y0 <= y <= y1

    arcs = tuple((u, v) for u, v in g.edges if inside(u) and inside(v))
    if not arcs:
        raise ScenarioError(source, f"{where}.region", "the box holds no arc (both ends of an arc must lie in it)")
    return arcs
