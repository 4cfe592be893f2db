"""The scenario file: loading, the validated :class:`Scenario`, generators, built-in scenarios.

A scenario says which floor, which fleet, which transport tasks and how the
coordinator decides (docs/contracts.md §2). Units: cm, seconds, state of charge (SoC) in [0, 1].

Every problem with a scenario, from unreadable file to a pickup that is not a port,
raises :class:`ScenarioError` whose ``str`` is one line ``SOURCE: FIELD: MESSAGE``
(the ``agvfleet`` command prints it verbatim and exits 2). Unknown keys are rejected
everywhere, so a typo such as ``socc:`` is an error and never silently ignored.

Fleet
    A list of ``{id, at, soc=1.0, tyre_wear=0, type, battery_health=1}``, or a generator
    ``{count, soc=1.0, tyre_wear=0, battery_health=1, at=None, type}`` whose
    ``soc``/``tyre_wear``/``battery_health`` are a number or a range ``[lo, hi]`` drawn
    uniformly (``battery_health``: the pack's state of health in (0, 1], the share of its
    rated capacity it holds; an aged pack also sags under load, :class:`agvfleet.physics.Battery`). Generated ids are ``AGV1..AGVn``. Start
    nodes: with ``at`` of exactly ``count`` nodes, AGVi starts at ``at[i-1]``; with a
    longer ``at`` list, ``count`` distinct nodes are drawn from it; without ``at``,
    distinct nodes are drawn among junctions and chargers first, then ports (ports
    left free for loading), one AGV per node.
Tasks
    A list of ``{id, pickup, dropoff, release=0, agv=None}`` (``agv`` pins the task
    to that vehicle), or a mapping ``{generator: {rate_per_hour, until, start=0, load=0.5},
    list: [...]}``: Poisson arrivals in ``[start, until)`` s (exponential gaps), each
    between two distinct ports drawn uniformly and carrying payload fraction ``load``; ids
    ``G1, G2, ...``.

The parts live beside this module: the typed records and :class:`ScenarioError` in
:mod:`agvfleet.scenario_config`, the pydantic schema in :mod:`agvfleet.scenario_schema`, the
checks of the sections against each other in :mod:`agvfleet.scenario_parse`, ``events:`` and
``faults:`` in :mod:`agvfleet.scenario_events`.

Randomness comes only from the ``numpy.random.Generator`` handed to
:meth:`Scenario.vehicles` and :meth:`Scenario.tasks`.

Example
-------
>>> import numpy as np
>>> s = load_builtin("paper-map")
>>> s.coordinator.policy
'estimated'
>>> [v.id for v in s.vehicles(np.random.default_rng(0))]
['AGV1', 'AGV2', 'AGV3', 'AGV4']
>>> parse_scenario({"name": "x", "floor": {"layout": "paper-map"},
...                 "fleet": [{"id": "A", "at": "J1", "sock": 1}]}, "demo.yaml")
Traceback (most recent call last):
...
agvfleet.scenario_config.ScenarioError: demo.yaml: fleet[0].sock: unknown field 'sock' (did you mean 'soc'? expected one of id, at, soc, tyre_wear, type, battery_health)
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np
import yaml

from agvfleet import yamlio
from agvfleet.checks import is_finite_number, is_whole
from agvfleet.floor import ShopFloor
from agvfleet.physics import DEFAULT_PAYLOAD
from agvfleet.safefile import MAX_SCENARIO_BYTES, read_input_text
from agvfleet.scenario_config import (MAX_TIME_S, CoordinatorConfig, FleetGenerator, ScenarioError, TaskGenerator,
                                      TaskSpec, VehicleSpec, natural_key, plain)
from agvfleet.scenario_events import parse_events, parse_faults
from agvfleet.scenario_parse import (check_estimator, check_lanes_rule, parking_and_ports, parse_coordinator,
                                     parse_fleet, parse_floor, parse_tasks, parse_vehicle_types)
from agvfleet.scenario_schema import _ScenarioModel, validate
from agvfleet.traffic import TRAFFIC_RULES
from agvfleet.traffic.lanes import LANE_LAYOUTS
from agvfleet.vehicles import BUILTIN_TYPES, DEFAULT_TYPE, VehicleType

__all__ = [
    "POLICIES", "ScenarioError", "VehicleSpec", "TaskSpec", "CoordinatorConfig", "Scenario",
    "load_scenario", "parse_scenario", "builtin_names", "builtin_yaml", "load_builtin",
]

from agvfleet.policies import POLICIES  # noqa: E402 (the one definition; the schema's Literal is built from it)

# ================================================================== scenario
@dataclass
class Scenario:
    """A validated scenario: floor, fleet (list or generator), tasks and coordinator set-up.

    Parameters
    ----------
    name : str
        Scenario name (letters, digits, ``._-``; it names the output directory).
    seed : int
        Seed for the run's random generators (>= 0).
    until_s : float or None
        Simulated time limit in s; None runs until every task has ended.
    floor : ShopFloor
        The validated floor.
    coordinator : CoordinatorConfig
        Policy, estimator and decision parameters.
    source : str
        Where the scenario came from (file name or ``"<builtin NAME>"``).
    """

    name: str
    seed: int
    until_s: float | None
    floor: ShopFloor
    coordinator: CoordinatorConfig
    source: str
    floor_spec: dict = field(repr=False, default_factory=dict)
    fleet_spec: tuple[VehicleSpec, ...] | FleetGenerator = field(repr=False, default=())
    task_list: tuple[TaskSpec, ...] = field(repr=False, default=())
    task_generator: TaskGenerator | None = field(repr=False, default=None)
    events: tuple = field(repr=False, default=())  # agvfleet.events.EventSpec, see agvfleet.scenario_events
    faults: Any = field(repr=False, default=None)  # agvfleet.events.FaultSpec or None
    vehicle_types: dict[str, VehicleType] = field(repr=False, default_factory=dict)

    @property
    def reference_type(self) -> str:
        """The type of the fleet's first AGV: the one the floor is characterised with (known
        without drawing anything)."""
        spec = self.fleet_spec
        if isinstance(spec, FleetGenerator):
            return spec.type
        return spec[0].type if spec else DEFAULT_TYPE

    def vehicle_type(self, name: str) -> VehicleType:
        """The type ``name``: the scenario's own, else a built-in (KeyError when neither)."""
        found = self.vehicle_types.get(name) or BUILTIN_TYPES.get(name)
        if found is None:
            raise KeyError(name)
        return found

    # ----------------------------------------------------------- expansion
    def vehicles(self, rng: np.random.Generator) -> list[VehicleSpec]:
        """The fleet at the start: the explicit list, or the generator drawn with ``rng``.

        Draw order (fixed, so a seed gives one fleet): start nodes, then SoC, then tyre wear,
        then battery health (drawn only when its range is not one number: fleets without it
        draw as before it existed).
        """
        spec = self.fleet_spec
        if not isinstance(spec, FleetGenerator):
            return list(spec)
        n = spec.count
        if spec.at is not None and len(spec.at) == n:
            starts = list(spec.at)
        elif spec.at is not None:
            starts = [spec.at[i] for i in rng.choice(len(spec.at), size=n, replace=False)]
        else:
            parking, ports = parking_and_ports(self.floor)
            if n <= len(parking):
                starts = [parking[i] for i in rng.choice(len(parking), size=n, replace=False)]
            else:
                starts = [parking[i] for i in rng.permutation(len(parking))]
                starts += [ports[i] for i in rng.choice(len(ports), size=n - len(parking), replace=False)]
        socs = rng.uniform(spec.soc[0], spec.soc[1], size=n)
        wears = rng.uniform(spec.tyre_wear[0], spec.tyre_wear[1], size=n)
        lo, hi = spec.battery_health
        healths = rng.uniform(lo, hi, size=n) if lo != hi else np.full(n, lo)
        ids = spec.ids()
        return [VehicleSpec(id=ids[i], at=str(starts[i]), soc=float(socs[i]), tyre_wear=float(wears[i]),
                            type=spec.type, battery_health=float(healths[i]))
                for i in range(n)]

    def tasks(self, rng: np.random.Generator) -> list[TaskSpec]:
        """Explicit tasks plus generated arrivals, sorted by (release_s, id).

        Generated arrivals form a Poisson process: gaps ~ Exponential(3600 / rate_per_hour) s
        from ``start`` until ``until`` (exclusive); for each arrival its gap is drawn, then
        (pickup, dropoff) as two distinct ports chosen uniformly.
        """
        out = list(self.task_list)
        gen = self.task_generator
        if gen is not None:
            ports = self.floor.ports
            mean_gap_s = 3600.0 / gen.rate_per_hour
            t = gen.start_s
            k = 0
            while True:
                t += float(rng.exponential(mean_gap_s))
                if t >= gen.until_s:
                    break
                i, j = rng.choice(len(ports), size=2, replace=False)
                k += 1
                out.append(TaskSpec(id=f"G{k}", pickup=ports[i], dropoff=ports[j], release_s=t, load=gen.load))
        out.sort(key=lambda task: (task.release_s, natural_key(task.id)))
        return out

    # ------------------------------------------------------------ overrides
    def with_overrides(self, *, seed: int | None = None, until_s: float | None = None,
                       policy: str | None = None, estimator: str | None = None,
                       traffic: str | None = None, lanes: str | None = None) -> "Scenario":
        """A copy with command-line flags applied (flags win over the file).

        Bad values raise :class:`ScenarioError` with field ``--seed``, ``--until``,
        ``--policy``, ``--estimator``, ``--traffic`` or ``--lanes``.
        """
        changes: dict[str, Any] = {}
        coord: dict[str, Any] = {}
        if seed is not None:
            if not is_whole(seed) or seed < 0:
                raise ScenarioError(self.source, "--seed", f"must be an integer >= 0, got {seed!r}")
            changes["seed"] = int(seed)
        if until_s is not None:
            if not is_finite_number(until_s) or until_s <= 0:
                raise ScenarioError(self.source, "--until", f"must be a number of seconds > 0, got {until_s!r}")
            if until_s > MAX_TIME_S:
                raise ScenarioError(self.source, "--until", f"must be at most {MAX_TIME_S:g} s, got {until_s!r}")
            changes["until_s"] = float(until_s)
        if policy is not None:
            if policy not in POLICIES:
                raise ScenarioError(self.source, "--policy", f"unknown policy {policy!r} (expected one of {', '.join(POLICIES)})")
            coord["policy"] = policy
        if traffic is not None:
            if traffic not in TRAFFIC_RULES:
                raise ScenarioError(self.source, "--traffic",
                                    f"unknown traffic rule {traffic!r} (expected one of {', '.join(TRAFFIC_RULES)})")
            coord["traffic"] = traffic
            if traffic != "pibt" and (self.faults is not None
                                      or any(e.kind in ("close", "breakdown") for e in self.events)):
                raise ScenarioError(self.source, "--traffic", f"the scenario's closures and breakdowns need pibt, "
                                                              f"not {traffic!r}")
        if lanes is not None:
            if lanes not in LANE_LAYOUTS:
                raise ScenarioError(self.source, "--lanes",
                                    f"unknown lanes {lanes!r} (expected one of {', '.join(LANE_LAYOUTS)})")
            coord["lanes"] = lanes
        check_lanes_rule(coord.get("lanes", self.coordinator.lanes), coord.get("traffic", self.coordinator.traffic),
                         self.source, "--lanes" if lanes is not None else "--traffic", "add --lanes none")
        if estimator is not None:
            check_estimator(estimator, self.source, "--estimator")
            coord["estimator"] = estimator
            if estimator != self.coordinator.estimator:
                coord["estimator_params"] = {}  # the file's parameters were for another estimator
        if coord:
            changes["coordinator"] = dataclasses.replace(self.coordinator, **coord)
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------- YAML
    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain data (what :func:`parse_scenario` reads back)."""
        data: dict[str, Any] = {"name": self.name, "seed": self.seed}
        if self.until_s is not None:
            data["until"] = self.until_s
        data["floor"] = plain(self.floor_spec)
        spec = self.fleet_spec
        if isinstance(spec, FleetGenerator):
            fleet: Any = {"count": spec.count, "soc": _range_out(spec.soc), "tyre_wear": _range_out(spec.tyre_wear)}
            if spec.at is not None:
                fleet["at"] = list(spec.at)
            if spec.type != DEFAULT_TYPE:
                fleet["type"] = spec.type
            if spec.battery_health != (1.0, 1.0):
                fleet["battery_health"] = _range_out(spec.battery_health)
        else:
            fleet = [{"id": v.id, "at": v.at, "soc": v.soc, "tyre_wear": v.tyre_wear,
                      **({"type": v.type} if v.type != DEFAULT_TYPE else {}),
                      **({"battery_health": v.battery_health} if v.battery_health != 1.0 else {})} for v in spec]
        data["fleet"] = fleet
        if self.vehicle_types:
            data["vehicles"] = {name: t.to_dict() for name, t in self.vehicle_types.items()}
        task_list = [_task_out(t) for t in self.task_list]
        if self.task_generator is not None:
            g = self.task_generator
            generator = {"rate_per_hour": g.rate_per_hour, "until": g.until_s, "start": g.start_s,
                         **({"load": g.load} if g.load != DEFAULT_PAYLOAD else {})}  # (run ids from before it)
            data["tasks"] = {"generator": generator, "list": task_list}
        else:
            data["tasks"] = task_list
        data["coordinator"] = plain(dataclasses.asdict(self.coordinator))
        if data["coordinator"]["charge_enough"] is None:  # off: the form (and run ids) from before it
            del data["coordinator"]["charge_enough"]
        if self.events:  # only when given: a scenario without events keeps its old form (and run ids)
            data["events"] = [plain(e.spec) for e in self.events]
        if self.faults is not None:
            data["faults"] = {"mtbf_h": self.faults.mtbf_h, "mttr_s": self.faults.mttr_s}
        return data

    def to_yaml(self) -> str:
        """The scenario as YAML text; :func:`load_scenario` reads it back to the same scenario."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None, width=110)


def _range_out(r: tuple[float, float]) -> Any:
    return r[0] if r[0] == r[1] else [r[0], r[1]]


def _task_out(t: TaskSpec) -> dict[str, Any]:
    out: dict[str, Any] = {"id": t.id, "pickup": t.pickup, "dropoff": t.dropoff, "release": t.release_s}
    if t.agv is not None:
        out["agv"] = t.agv
    out["load"] = t.load  # always: a round trip must not turn an empty task (0.0) into the default
    return out



# ================================================================= parsing
def parse_scenario(data: object, source: str, base_dir: str | os.PathLike | None = None) -> Scenario:
    """Validate plain data (a parsed scenario file) into a :class:`Scenario`.

    A floor ``file:`` given by a relative path is taken from ``base_dir`` (the scenario
    file's folder; None: the current folder).

    >>> s = parse_scenario({"name": "tiny", "floor": {"layout": "paper-map"},
    ...                     "fleet": [{"id": "A1", "at": "J1"}],
    ...                     "tasks": [{"id": "T1", "pickup": "P5", "dropoff": "P16", "agv": "A1"}]}, "tiny.yaml")
    >>> s.tasks(None)
    [TaskSpec(id='T1', pickup='P5', dropoff='P16', release_s=0.0, agv='A1', load=0.5)]
    """
    if data is None:
        raise ScenarioError(source, "file", "the file is empty (expected a scenario mapping with name, floor, fleet, ...)")
    if not isinstance(data, dict):
        raise ScenarioError(source, "top-level", f"must be a mapping with name, floor, fleet, ... got a {type(data).__name__}")
    top = validate(_ScenarioModel, data, source, "")
    floor, floor_spec = parse_floor(top.floor, top.fleet, top.name, source, base_dir)
    vehicle_types = parse_vehicle_types(top.vehicles, source)
    fleet_spec = parse_fleet(top.fleet, floor, source, {**BUILTIN_TYPES, **vehicle_types})
    vehicle_ids = fleet_spec.ids() if isinstance(fleet_spec, FleetGenerator) else [v.id for v in fleet_spec]
    task_list, task_generator = parse_tasks(top.tasks, floor, set(vehicle_ids), source)
    coordinator = parse_coordinator(top.coordinator, source)
    events, faults = (), None
    if top.events is not None or top.faults is not None:
        events = parse_events(top.events, floor, vehicle_ids, coordinator.traffic, source)
        faults = parse_faults(top.faults, coordinator.traffic, source)
    return Scenario(
        name=top.name, seed=top.seed, until_s=None if top.until is None else float(top.until),
        floor=floor, coordinator=coordinator, source=source, floor_spec=floor_spec,
        fleet_spec=fleet_spec, task_list=tuple(task_list), task_generator=task_generator,
        events=events, faults=faults, vehicle_types=vehicle_types)


# ========================================================= YAML loading
def _parse_yaml(text: str, source: str) -> Any:
    if not text.strip():
        raise ScenarioError(source, "file", "the file is empty (expected a scenario mapping with name, floor, fleet, ...)")
    try:
        data = yamlio.load(text)
    except yaml.YAMLError as err:
        message = yamlio.error_message(err)
        raise ScenarioError(source, "yaml", "nested too deeply to be a scenario" if message == "nested too deeply"
                            else message) from None
    except RecursionError:
        raise ScenarioError(source, "yaml", "nested too deeply to be a scenario") from None
    if data is None:
        raise ScenarioError(source, "file", "the file holds no data, only comments (expected a scenario mapping)")
    return data



# ================================================================ entry points
def load_scenario(path: str | os.PathLike) -> Scenario:
    """Read and validate a scenario file; every problem raises :class:`ScenarioError`."""
    source = os.fspath(path)
    # a regular file of at most MAX_SCENARIO_BYTES; a FIFO or a device is refused at once
    text = read_input_text(path, MAX_SCENARIO_BYTES, "a scenario file", ScenarioError, source)
    return parse_scenario(_parse_yaml(text, source), source, base_dir=os.path.dirname(source) or ".")


def builtin_names() -> list[str]:
    """Names of the built-in scenarios (files in ``agvfleet/scenarios/``)."""
    folder = resources.files("agvfleet.scenarios")
    return sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))


def builtin_yaml(name: str) -> str:
    """The YAML text of a built-in scenario (what ``agvfleet scenario NAME`` prints)."""
    names = builtin_names()
    if name not in names:
        raise ScenarioError("scenario", "NAME", f"unknown built-in scenario {name!r} (expected one of {', '.join(names)})")
    return resources.files("agvfleet.scenarios").joinpath(f"{name}.yaml").read_text(encoding="utf-8")


def load_builtin(name: str) -> Scenario:
    """A built-in scenario, validated (source ``"<builtin NAME>"``)."""
    source = f"<builtin {name}>"
    return parse_scenario(_parse_yaml(builtin_yaml(name), source), source)
