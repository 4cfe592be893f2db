"""The checks of a scenario's sections against each other: floor, vehicle types, fleet, tasks, coordinator.

The schema (:mod:`agvfleet.scenario_schema`) has checked each section's shape; here a fleet's
start nodes are checked against the floor, a task's ports against the floor and its pinned AGV
against the fleet, the coordinator's estimator against :mod:`agvfleet.estimators`, and sizes
against the limits before anything is built. Every problem raises
:class:`agvfleet.scenario_config.ScenarioError`.

>>> floor = ShopFloor.builtin("paper-map")
>>> parse_fleet({"count": 2, "at": ["J1", "J2"]}, floor, "demo.yaml", {}).ids()
['AGV1', 'AGV2']
>>> parse_tasks([{"id": "T1", "pickup": "P5", "dropoff": "J1"}], floor, set(), "demo.yaml")
Traceback (most recent call last):
...
agvfleet.scenario_config.ScenarioError: demo.yaml: tasks[0].dropoff: 'J1' is a junction, a dropoff must be a port
"""

from __future__ import annotations

import os
import re
from typing import Any

from agvfleet.checks import is_whole
from agvfleet.estimators import create as create_estimator
from agvfleet.estimators import names as estimator_names
from agvfleet.floor import MAX_NODES, FloorError, ShopFloor, show_value
from agvfleet.importers import FloorFileError, load_floor_spec
from agvfleet.scenario_config import (MAX_GENERATED_TASKS, CoordinatorConfig, FleetGenerator, ScenarioError,
                                      TaskGenerator, TaskSpec, VehicleSpec, natural_key, plain)
from agvfleet.scenario_schema import (_TASK_LIST, _VEHICLE_LIST, _CoordinatorModel, _FleetGeneratorModel,
                                      _FloorModel, _TasksMappingModel, validate)
from agvfleet.vehicles import DEFAULT_TYPE, VehicleType

__all__ = ["parse_floor", "parse_vehicle_types", "parse_fleet", "parse_tasks", "parse_coordinator",
           "check_estimator", "parking_and_ports"]

_GENERATED_TASK_ID = re.compile(r"G\d+")


# ====================================================================== floor
def parse_floor(raw: dict[str, Any], fleet: Any, scenario_name: str, source: str,
                base_dir: str | os.PathLike | None) -> tuple[ShopFloor, dict]:
    """The ``floor:`` section built (a layout, nodes and arcs, or a ``file:``), and its spec as
    ``to_yaml`` writes it back; the sizes of floor and ``fleet`` are checked from the text first."""
    validate(_FloorModel, raw, source, "floor")
    _check_sizes(raw, fleet, source)
    floor_spec = dict(raw)
    if "file" in floor_spec:
        return _floor_file(floor_spec, source, base_dir)
    try:
        floor = ShopFloor.from_spec(plain(floor_spec),
                                    name=str(floor_spec.get("name") or floor_spec.get("layout") or scenario_name))
    except FloorError as err:
        raise ScenarioError(source, err.field, err.message) from None
    except (TypeError, ValueError, KeyError) as err:  # shapes floor.py does not anticipate
        raise ScenarioError(source, "floor", f"invalid floor: {err}") from None
    return floor, floor_spec


def _check_sizes(floor: dict[str, Any], fleet: Any, source: str) -> None:
    """The floor's and the fleet's sizes as the text gives them, checked before anything is
    built: at most MAX_NODES nodes, and no more AGVs than nodes (a node holds one AGV)."""
    nodes = 0
    layout = floor.get("layout")
    m = re.fullmatch(r"grid:(\d+)x(\d+)", layout) if isinstance(layout, str) else None
    if m:
        nodes += int(m.group(1)) * int(m.group(2))
    elif layout in ("paper-fig", "paper-map"):
        nodes += ShopFloor.builtin(layout).graph.number_of_nodes()
    if isinstance(floor.get("nodes"), list):
        nodes += len(floor["nodes"])
    if nodes > MAX_NODES:
        where = "floor.layout" if m and not floor.get("nodes") else "floor.nodes"
        raise ScenarioError(source, where, f"{nodes:,} nodes is beyond the limit of {MAX_NODES:,}")
    known = "file" not in floor and nodes > 0  # a floor file's size is known once it is read
    limit = nodes if known else MAX_NODES
    if isinstance(fleet, dict):
        count = fleet.get("count")
        if is_whole(count) and count > limit:
            raise ScenarioError(source, "fleet.count", f"{count:,} AGVs do not fit on a floor of "
                                f"{'' if known else 'at most '}{limit:,} nodes (a node holds one AGV)")
    elif isinstance(fleet, list) and len(fleet) > limit:
        raise ScenarioError(source, "fleet", f"{len(fleet):,} AGVs do not fit on a floor of "
                            f"{'' if known else 'at most '}{limit:,} nodes (a node holds one AGV)")


def _floor_file(spec: dict[str, Any], source: str, base_dir: str | os.PathLike | None) -> tuple[ShopFloor, dict]:
    """``floor: {file, format, <options>}``: the imported floor, and the spec with the file's
    absolute path (so that ``to_yaml`` reads back wherever it is written)."""
    others = sorted(set(spec) & {"layout", "nodes", "arcs"})
    if others:
        raise ScenarioError(source, f"floor.{others[0]}", "a floor from a file cannot also have layout, nodes or arcs")
    try:
        floor, path = load_floor_spec(plain(spec), base_dir)
    except FloorFileError as err:
        if err.option:
            raise ScenarioError(source, f"floor.{err.field}", f"{err.message} ({err.source})") from None
        raise ScenarioError(err.source, err.field, err.message) from None
    return floor, {**spec, "file": path}


# ============================================================= vehicle types
def parse_vehicle_types(raw: dict, source: str) -> dict[str, VehicleType]:
    """``vehicles: {NAME: {...}}`` -> types (the fields the entry leaves out are the paper robot's)."""
    out = {}
    for name, entry in raw.items():
        given = {k: getattr(entry, k) for k in type(entry).model_fields if k in entry.model_fields_set}
        try:
            out[name] = VehicleType.from_spec(name, given)
        except ValueError as err:
            field_name, _, message = str(err).partition(": ")
            raise ScenarioError(source, f"vehicles.{name}.{field_name}", message) from None
    return out


def _check_type(name: str | None, types_known: dict[str, VehicleType], field_name: str, source: str) -> str:
    if name is None:
        return DEFAULT_TYPE
    if name not in types_known:
        raise ScenarioError(source, field_name, f"unknown vehicle type {name!r} "
                                                f"(expected one of {', '.join(sorted(types_known))})")
    return name


# ====================================================================== fleet
def parse_fleet(raw: Any, floor: ShopFloor, source: str,
                types_known: dict[str, VehicleType]) -> tuple[VehicleSpec, ...] | FleetGenerator:
    """The ``fleet:`` section: a list of AGVs (each on its own node, one from which a port can be
    reached), or a generator; a vehicle type must be one of ``types_known``."""
    g = floor.graph
    n_nodes = g.number_of_nodes()
    if isinstance(raw, (list, tuple)):
        if not raw:
            raise ScenarioError(source, "fleet", "the fleet is empty (give at least one AGV)")
        entries = validate(_VEHICLE_LIST, list(raw), source, "fleet")
        can_start = _can_start(floor)
        seen_ids: dict[str, int] = {}
        seen_nodes: dict[str, str] = {}
        out = []
        for i, v in enumerate(entries):
            if v.id in seen_ids:
                raise ScenarioError(source, f"fleet[{i}].id", f"duplicate AGV id {v.id!r} (first at fleet[{seen_ids[v.id]}])")
            seen_ids[v.id] = i
            if v.at not in g:
                raise ScenarioError(source, f"fleet[{i}].at", f"unknown node {v.at!r}")
            if v.at in seen_nodes:
                raise ScenarioError(source, f"fleet[{i}].at",
                                    f"node {v.at!r} already holds {seen_nodes[v.at]} (a node holds one AGV)")
            seen_nodes[v.at] = v.id
            _check_start(can_start, v.at, f"fleet[{i}].at", source)
            kind = _check_type(v.type, types_known, f"fleet[{i}].type", source)
            out.append(VehicleSpec(id=v.id, at=v.at, soc=float(v.soc), tyre_wear=float(v.tyre_wear), type=kind,
                                   battery_health=float(v.battery_health)))
        return tuple(out)
    if isinstance(raw, dict):
        gen = validate(_FleetGeneratorModel, raw, source, "fleet")
        can_start = _can_start(floor)
        if gen.at is not None:
            seen: set[str] = set()
            for i, node in enumerate(gen.at):
                if node not in g:
                    raise ScenarioError(source, f"fleet.at[{i}]", f"unknown node {node!r}")
                if node in seen:
                    raise ScenarioError(source, f"fleet.at[{i}]", f"node {node!r} listed twice (a node holds one AGV)")
                seen.add(node)
                _check_start(can_start, node, f"fleet.at[{i}]", source)
            if len(gen.at) < gen.count:
                raise ScenarioError(source, "fleet.at", f"{len(gen.at)} start nodes for {gen.count} AGVs (a node holds one AGV)")
        else:
            if gen.count > len(can_start):
                where = "" if len(can_start) == n_nodes else f" ({len(can_start)} of them can reach a port)"
                raise ScenarioError(source, "fleet.count",
                                    f"{gen.count} AGVs do not fit on a floor of {n_nodes} nodes{where} (a node holds one AGV)")
        return FleetGenerator(count=gen.count, soc=gen.soc, tyre_wear=gen.tyre_wear,
                              at=None if gen.at is None else tuple(gen.at),
                              type=_check_type(gen.type, types_known, "fleet.type", source),
                              battery_health=gen.battery_health)
    raise ScenarioError(source, "fleet", f"must be a list of AGVs or a generator mapping {{count, soc, ...}}, got {show_value(raw)}")


def _can_start(floor: ShopFloor) -> set[str]:
    """Nodes an AGV may start on: those from which a port can be reached (all, without ports)."""
    if not floor.ports:
        return set(floor.graph.nodes)
    # Ports are mutually reachable (floor validation), so reaching one port reaches all.
    return floor.reaching(floor.ports[0])


def parking_and_ports(floor: ShopFloor) -> tuple[list[str], list[str]]:
    """Start-node pools for a generated fleet, in graph order: non-port nodes first, then ports."""
    can_start = _can_start(floor)
    parking = [n for n, d in floor.graph.nodes(data=True) if d["kind"] != "port" and n in can_start]
    return parking, [p for p in floor.ports if p in can_start]


def _check_start(can_start: set[str], node: str, field_name: str, source: str) -> None:
    if node not in can_start:
        raise ScenarioError(source, field_name, f"an AGV at {node!r} could never reach a port")


# ====================================================================== tasks
def parse_tasks(raw: Any, floor: ShopFloor, vehicle_ids: set[str],
                source: str) -> tuple[list[TaskSpec], TaskGenerator | None]:
    """The ``tasks:`` section (a list, or a mapping with a generator and a list): the listed tasks,
    each between two ports the floor joins and pinned (if at all) to an AGV of ``vehicle_ids``,
    and the generator."""
    tasks, generator, prefix = _read_tasks(raw, source)
    _check_tasks(tasks, generator, prefix, floor, vehicle_ids, source)
    return tasks, generator


def _read_tasks(raw: Any, source: str) -> tuple[list[TaskSpec], TaskGenerator | None, str]:
    if raw is None:
        return [], None, "tasks"
    if isinstance(raw, (list, tuple)):
        entries, gen, prefix = validate(_TASK_LIST, list(raw), source, "tasks"), None, "tasks"
    elif isinstance(raw, dict):
        mapping = validate(_TasksMappingModel, raw, source, "tasks")
        entries, gen, prefix = mapping.list, mapping.generator, "tasks.list"
    else:
        raise ScenarioError(source, "tasks", f"must be a list of tasks or a mapping {{generator, list}}, got {show_value(raw)}")
    generator = None
    if gen is not None:
        if gen.until <= gen.start:
            raise ScenarioError(source, "tasks.generator.until", f"must be after start ({gen.start} s), got {gen.until}")
        expected = gen.rate_per_hour * (gen.until - gen.start) / 3600.0
        if expected > MAX_GENERATED_TASKS:
            raise ScenarioError(source, "tasks.generator.rate_per_hour",
                                f"would generate about {expected:.3g} tasks (limit {MAX_GENERATED_TASKS})")
        generator = TaskGenerator(rate_per_hour=float(gen.rate_per_hour), until_s=float(gen.until),
                                  start_s=float(gen.start), load=float(gen.load))
    tasks = [TaskSpec(id=t.id, pickup=t.pickup, dropoff=t.dropoff, release_s=float(t.release), agv=t.agv,
                      load=float(t.load))
             for t in entries]
    return tasks, generator, prefix


def _check_tasks(tasks: list[TaskSpec], generator: TaskGenerator | None, prefix: str, floor: ShopFloor,
                 vehicle_ids: set[str], source: str) -> None:
    g = floor.graph
    if generator is not None and len(floor.ports) < 2:
        raise ScenarioError(source, "tasks.generator", f"needs at least two ports, the floor has {len(floor.ports)}")
    seen: dict[str, int] = {}
    for i, t in enumerate(tasks):
        here = f"{prefix}[{i}]"
        if t.id in seen:
            raise ScenarioError(source, f"{here}.id", f"duplicate task id {t.id!r} (first at {prefix}[{seen[t.id]}])")
        seen[t.id] = i
        if generator is not None and _GENERATED_TASK_ID.fullmatch(t.id):
            raise ScenarioError(source, f"{here}.id", f"ids G1, G2, ... are reserved for generated tasks, got {t.id!r}")
        for end in ("pickup", "dropoff"):
            node = getattr(t, end)
            if node not in g:
                raise ScenarioError(source, f"{here}.{end}", f"unknown node {node!r}")
            kind = g.nodes[node]["kind"]
            if kind != "port":
                raise ScenarioError(source, f"{here}.{end}", f"{node!r} is a {kind}, a {end} must be a port")
        if t.pickup == t.dropoff:  # (a dropoff is reachable: the floor's ports reach each other)
            raise ScenarioError(source, f"{here}.dropoff", f"same as the pickup {t.pickup!r}")
        if t.agv is not None and t.agv not in vehicle_ids:
            raise ScenarioError(source, f"{here}.agv", f"pinned to unknown AGV {t.agv!r} (the fleet has {_id_list(vehicle_ids)})")


def _id_list(ids: set[str]) -> str:
    ordered = sorted(ids, key=natural_key)
    return ", ".join(ordered[:8]) + (", ..." if len(ordered) > 8 else "")


# =============================================================== coordinator
def parse_coordinator(c: _CoordinatorModel, source: str) -> CoordinatorConfig:
    """The validated ``coordinator:`` section as a :class:`CoordinatorConfig` (the estimator
    must be known and accept its parameters; ``charge_below``, ``reserve_soc`` and ``idle_charge_below`` below ``charge_to``,
    ``charge_enough`` between ``charge_below`` and ``charge_to``)."""
    check_estimator(c.estimator, source, "coordinator.estimator")
    _check_estimator_params(c.estimator, plain(c.estimator_params), source)
    coordinator = CoordinatorConfig(
        policy=c.policy, estimator=c.estimator, estimator_params=plain(c.estimator_params),
        reassign_margin=float(c.reassign_margin), charge_below=float(c.charge_below), batch=c.batch,
        load_s=float(c.load_s), unload_s=float(c.unload_s), traffic=c.traffic, range_aware=c.range_aware,
        reserve_soc=float(c.reserve_soc), charge_to=float(c.charge_to), idle_charge_below=float(c.idle_charge_below),
        charge_enough=None if c.charge_enough is None else float(c.charge_enough),
        confidence_z=float(c.confidence_z), switch_needs_report=c.switch_needs_report,
        fleet_prior=c.fleet_prior, lanes=c.lanes, lane_factor=float(c.lane_factor), admission=c.admission,
        port_cap=c.port_cap, dwell=c.dwell)
    check_lanes_rule(coordinator.lanes, coordinator.traffic, source, "coordinator.lanes",
                     "set traffic: pibt, or lanes: none")
    if not coordinator.charge_below < coordinator.charge_to:
        raise ScenarioError(source, "coordinator.charge_below",
                            f"must be below charge_to ({coordinator.charge_to}), got {coordinator.charge_below}")
    if not coordinator.reserve_soc < coordinator.charge_to:
        raise ScenarioError(source, "coordinator.reserve_soc",
                            f"must be below charge_to ({coordinator.charge_to}), got {coordinator.reserve_soc}")
    if not coordinator.idle_charge_below < coordinator.charge_to:  # (else an idle AGV charges for ever)
        raise ScenarioError(source, "coordinator.idle_charge_below",
                            f"must be below charge_to ({coordinator.charge_to}), got {coordinator.idle_charge_below}")
    enough = coordinator.charge_enough
    if enough is not None and not coordinator.charge_below < enough < coordinator.charge_to:
        raise ScenarioError(source, "coordinator.charge_enough", f"must lie between charge_below "
                            f"({coordinator.charge_below}) and charge_to ({coordinator.charge_to}), got {enough}")
    return coordinator


def check_lanes_rule(lanes: str, traffic: str, source: str, field_name: str, fix: str) -> None:
    """Lanes steer only the ``pibt`` rule's fields: any other rule with lanes is an error (``fix`` says what to do)."""
    if lanes != "none" and traffic != "pibt":
        raise ScenarioError(source, field_name, f"lanes steer the pibt rule's cost-to-go fields; "
                            f"the {traffic!r} rule plans without them ({fix})")


def check_estimator(name: str, source: str, field_name: str) -> None:
    """``name`` must be in the estimator registry (:func:`agvfleet.estimators.names`)."""
    known = estimator_names()
    if name not in known:
        raise ScenarioError(source, field_name, f"unknown estimator {name!r} (expected one of {', '.join(known)})")


def _check_estimator_params(name: str, params: dict, source: str) -> None:
    """The estimator must accept its parameters (names and ranges)."""
    try:
        create_estimator(name, **params)
    except (ValueError, TypeError) as err:
        raise ScenarioError(source, "coordinator.estimator_params", str(err)) from None
