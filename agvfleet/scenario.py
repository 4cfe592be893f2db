"""The scenario file: schema (validated with pydantic), generators, built-in scenarios.

A scenario says which floor, which fleet, which transport tasks and how the
coordinator decides (DESIGN.md §5). Units: cm, seconds, state of charge (SoC) in [0, 1].

Every problem with a scenario, from unreadable file to a pickup that is not a port,
raises :class:`ScenarioError` whose ``str`` is one line ``SOURCE: FIELD: MESSAGE``
(the ``agvfleet`` command prints it verbatim and exits 2). Unknown keys are rejected
everywhere, so a typo such as ``socc:`` is an error and never silently ignored.

Fleet
    A list of ``{id, at, soc=1.0, tyre_wear=0}``, or a generator
    ``{count, soc=1.0, tyre_wear=0, at=None}`` whose ``soc``/``tyre_wear`` are a number
    or a range ``[lo, hi]`` drawn uniformly. Generated ids are ``AGV1..AGVn``. Start
    nodes: with ``at`` of exactly ``count`` nodes, AGVi starts at ``at[i-1]``; with a
    longer ``at`` list, ``count`` distinct nodes are drawn from it; without ``at``,
    distinct nodes are drawn among junctions and chargers first, then ports (ports
    left free for loading), one AGV per node.
Tasks
    A list of ``{id, pickup, dropoff, release=0, agv=None}`` (``agv`` pins the task
    to that vehicle), or a mapping ``{generator: {rate_per_hour, until, start=0},
    list: [...]}``: Poisson arrivals in ``[start, until)`` s (exponential gaps), each
    between two distinct ports drawn uniformly; ids ``G1, G2, ...``.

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
agvfleet.scenario.ScenarioError: demo.yaml: fleet[0].sock: unknown field 'sock' (did you mean 'soc'? expected one of id, at, soc, tyre_wear, type)
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import types
import typing
from dataclasses import dataclass, field
from importlib import resources
from typing import Annotated, Any, Literal

import networkx as nx
import numpy as np
import yaml
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter, ValidationError

from agvfleet import yamlio
from agvfleet.floor import MAX_NODES, FloorError, ShopFloor, show_value
from agvfleet.physics import CHARGE_TO, DEFAULT_PAYLOAD
from agvfleet.safefile import MAX_SCENARIO_BYTES, InputFileError, read_regular
from agvfleet.traffic import TRAFFIC_RULES
from agvfleet.vehicles import BUILTIN_TYPES, DEFAULT_TYPE, VehicleType

__all__ = [
    "POLICIES", "ScenarioError", "VehicleSpec", "TaskSpec", "CoordinatorConfig", "Scenario",
    "load_scenario", "parse_scenario", "builtin_names", "builtin_yaml", "load_builtin",
]

from agvfleet.policies import POLICIES  # noqa: E402 (the one definition; the Literal below is checked against it)

#: Estimator names accepted while ``agvfleet.estimators`` cannot be imported.
FALLBACK_ESTIMATORS = ("lsmw", "rls", "rls-vff", "kf", "kf-trend", "euclidean", "static")

#: Upper bound on the expected number of generated tasks (guards against a typo
#: such as ``rate_per_hour: 1e9`` filling the memory).
MAX_GENERATED_TASKS = 1_000_000
#: Upper bound on every time in a scenario (s): about 32 years of simulated operation,
#: where a double still resolves 0.2 microseconds (guards against ``until: 1e300``).
MAX_TIME_S = 1e9

_GENERATED_TASK_ID = re.compile(r"G\d+")
_NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"


# ===================================================================== errors
class ScenarioError(ValueError):
    """A scenario is invalid.

    Parameters
    ----------
    source : str
        The file name, or ``"<builtin NAME>"``, or ``"scenario"``.
    field : str
        Dotted/indexed path of the offending entry, e.g. ``"fleet[2].soc"``.
    message : str
        What is wrong (one line).
    """

    def __init__(self, source: str, field: str, message: str):
        self.source = str(source)
        self.field = str(field)
        # One line, always: the CLI prints str(err) as the single stderr line.
        self.message = " ".join(str(message).split())
        super().__init__(f"{self.source}: {self.field}: {self.message}")

    def __str__(self) -> str:
        return f"{self.source}: {self.field}: {self.message}"


# ============================================================ public records
@dataclass(frozen=True)
class VehicleSpec:
    """One AGV at the start: ``id``, start node ``at``, ``soc`` in [0, 1], ``tyre_wear`` in [0, 1),
    and its vehicle ``type`` (a name in the scenario's ``vehicles`` or :data:`agvfleet.vehicles.BUILTIN_TYPES`)."""

    id: str
    at: str
    soc: float
    tyre_wear: float = 0.0
    type: str = DEFAULT_TYPE


@dataclass(frozen=True)
class TaskSpec:
    """One transport task: carry from port ``pickup`` to port ``dropoff``, released at
    ``release_s`` seconds; ``agv`` pins it to that vehicle (None: the coordinator chooses);
    ``load`` is the payload fraction carried (0 = empty, 1 = rated payload)."""

    id: str
    pickup: str
    dropoff: str
    release_s: float
    agv: str | None = None
    load: float = DEFAULT_PAYLOAD


@dataclass(frozen=True)
class CoordinatorConfig:
    """How the coordinator decides.

    Parameters
    ----------
    policy : str
        Cost policy, one of :data:`POLICIES`.
    estimator : str
        Estimator name known to ``agvfleet.estimators.create``.
    estimator_params : dict
        Keyword arguments for that estimator.
    reassign_margin : float
        Re-assign a task when another AGV is cheaper by this fraction (>= 0).
    charge_below : float
        Send an AGV to a charger below this SoC, in [0, CHARGE_TO) (chargers stop at 0.95).
    batch : bool
        Assign open tasks in batches (optimal assignment) instead of one by one.
    load_s, unload_s : float
        Time to load at the pickup / unload at the dropoff port, in s (>= 0).
    traffic : str
        The traffic rule, one of :data:`agvfleet.traffic.TRAFFIC_RULES`: ``pibt`` (Causal
        PIBT, the default) or ``reserve`` (the earlier rule, for comparison).
    range_aware : bool
        Range-aware dispatch (default True, on floors with a charger): an AGV takes a task only
        if its reported SoC less the predicted charge to the pickup, the dropoff and on to the
        nearest charger stays >= ``reserve_soc``; otherwise it charges first
        (:mod:`agvfleet.charging`). False: any AGV above ``charge_below`` takes any task.
    reserve_soc : float
        The charge range-aware dispatch keeps in hand at the charger, in [0, charge_to) (0.10).
    charge_to : float
        A charger stops at this SoC, in (charge_below, 1] (0.95).
    idle_charge_below : float
        Opportunity charging: an AGV left idle (no task for it) below this SoC goes to a free
        charger (default 0: off; it has an effect only above ``charge_below``).
    confidence_z : float
        Confidence-aware re-assignment (``estimated``): the margin grows by this many standard
        deviations of the two AGVs' condition factors (default 0: off).
    """

    policy: str = "estimated"
    estimator: str = "kf"
    estimator_params: dict = field(default_factory=dict)
    reassign_margin: float = 0.10
    charge_below: float = 0.20
    batch: bool = False
    load_s: float = 2.0
    unload_s: float = 2.0
    traffic: str = TRAFFIC_RULES[0]
    range_aware: bool = True
    reserve_soc: float = 0.10
    charge_to: float = CHARGE_TO
    idle_charge_below: float = 0.0
    confidence_z: float = 0.0


@dataclass(frozen=True)
class _FleetGenerator:
    count: int
    soc: tuple[float, float]
    tyre_wear: tuple[float, float]
    at: tuple[str, ...] | None
    type: str = DEFAULT_TYPE


@dataclass(frozen=True)
class _TaskGenerator:
    rate_per_hour: float
    until_s: float
    start_s: float


# ============================================================ pydantic schema
def _as_id(value: Any) -> Any:
    # YAML reads `at: 7` as an int; ids are text, so accept ints and keep everything else
    # for the strict str check (which rejects bool, float, lists ...).
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    if isinstance(value, str) and not value.strip():
        raise ValueError("an id cannot be empty")
    return value


Id = Annotated[str, BeforeValidator(_as_id)]


def _range(lo_bound: float, hi_bound: float, hi_open: bool = False):
    """Before-validator for ``number`` or ``[lo, hi]`` within bounds -> (lo, hi)."""
    hi_text = f"< {hi_bound}" if hi_open else f"<= {hi_bound}"

    def check(value: Any) -> tuple[float, float]:
        try:
            if _is_number(value):
                lo = hi = float(value)
            elif isinstance(value, (list, tuple)) and len(value) == 2 and all(_is_number(v) for v in value):
                lo, hi = float(value[0]), float(value[1])
            else:
                raise ValueError(f"must be a number or a range [lo, hi], got {show_value(value)}")
        except OverflowError:
            raise ValueError(f"must be finite, got {show_value(value)}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"must be finite, got {value!r}")
        if lo > hi:
            raise ValueError(f"range [lo, hi] needs lo <= hi, got {value!r}")
        if lo < lo_bound or hi > hi_bound or (hi_open and hi >= hi_bound):
            raise ValueError(f"must lie in {lo_bound} <= value {hi_text}, got {value!r}")
        return (lo, hi)

    return BeforeValidator(check)


class _Model(BaseModel):
    # strict: a string is never a number ("0.5" is an error, not 0.5); ints pass as floats.
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class _VehicleModel(_Model):
    id: Id
    at: Id
    soc: float = Field(1.0, ge=0.0, le=1.0)
    tyre_wear: float = Field(0.0, ge=0.0, lt=1.0)
    type: Id | None = None  # a vehicle type: a key of ``vehicles`` or a built-in one


class _FleetGeneratorModel(_Model):
    count: int = Field(ge=1)
    soc: Annotated[tuple[float, float], _range(0.0, 1.0)] = (1.0, 1.0)
    tyre_wear: Annotated[tuple[float, float], _range(0.0, 1.0, hi_open=True)] = (0.0, 0.0)
    at: list[Id] | None = None
    type: Id | None = None


class _VehicleTypeModel(_Model):
    """A vehicle type's datasheet (agvfleet.vehicles.VehicleType checks how the fields agree)."""

    battery_mah: float = Field(None, gt=0.0, le=1e7)
    cells: int = Field(None, ge=1, le=1000)
    nominal_v: float = Field(None, gt=0.0, le=1200.0)
    max_speed_cm_s: float = Field(None, gt=0.0)
    payload_kg: float = Field(None, ge=0.0, le=1e5)
    idle_current_a: float = Field(None, gt=0.0, le=1e4)
    drive_current_a: float = Field(None, gt=0.0, le=1e4)
    charge_c_rate: float = Field(None, gt=0.0, le=10.0)


class _TaskModel(_Model):
    id: Id
    pickup: Id
    dropoff: Id
    release: float = Field(0.0, ge=0.0, le=MAX_TIME_S)
    agv: Id | None = None
    load: float = Field(DEFAULT_PAYLOAD, ge=0.0, le=1.0)  # payload fraction


class _TaskGeneratorModel(_Model):
    rate_per_hour: float = Field(gt=0.0)
    until: float = Field(gt=0.0, le=MAX_TIME_S)
    start: float = Field(0.0, ge=0.0, le=MAX_TIME_S)


class _TasksMappingModel(_Model):
    generator: _TaskGeneratorModel | None = None
    list: typing.List[_TaskModel] = []  # noqa: UP006 - the field is called `list`


class _FloorModel(_Model):
    # Shape only; ShopFloor.from_spec checks nodes and arcs, agvfleet.importers a file's options.
    layout: str | None = None
    name: str | None = None
    nodes: list[dict[str, Any]] | None = None
    arcs: list[dict[str, Any]] | None = None
    file: str | None = None
    format: Literal["rmf", "opentcs", "movingai", "agvfleet"] | None = None
    level: Id | None = None
    graph: int | None = Field(None, ge=0)
    cell_cm: float | None = Field(None, gt=0.0, le=1e6)
    ports: int | list[Id] | None = None
    chargers: int | list[Id] | None = None
    skip_locked: bool | None = None


class _CoordinatorModel(_Model):
    policy: Literal["euclidean", "static", "estimated"] = "estimated"
    estimator: str = "kf"
    estimator_params: dict[str, Any] = {}
    reassign_margin: float = Field(0.10, ge=0.0)
    charge_below: float = Field(0.20, ge=0.0, lt=1.0)  # below charge_to (checked), else charging never ends
    batch: bool = False
    load_s: float = Field(2.0, ge=0.0, le=MAX_TIME_S)
    unload_s: float = Field(2.0, ge=0.0, le=MAX_TIME_S)
    traffic: Literal["pibt", "reserve"] = TRAFFIC_RULES[0]
    range_aware: bool = True
    reserve_soc: float = Field(0.10, ge=0.0, lt=1.0)
    charge_to: float = Field(CHARGE_TO, gt=0.0, le=1.0)
    idle_charge_below: float = Field(0.0, ge=0.0, le=1.0)
    confidence_z: float = Field(0.0, ge=0.0, le=10.0)


class _ScenarioModel(_Model):
    name: str = Field(min_length=1, max_length=100, pattern=_NAME_PATTERN)
    seed: int = Field(0, ge=0)
    until: float | None = Field(None, gt=0.0, le=MAX_TIME_S)
    floor: dict[str, Any]
    fleet: Any
    tasks: Any = []
    vehicles: dict[Id, _VehicleTypeModel] = {}
    coordinator: _CoordinatorModel = _CoordinatorModel()
    events: Any = None  # checked by agvfleet.scenario_events
    faults: Any = None


assert POLICIES == typing.get_args(_CoordinatorModel.model_fields["policy"].annotation)
assert TRAFFIC_RULES == typing.get_args(_CoordinatorModel.model_fields["traffic"].annotation)

_VEHICLE_LIST = list[_VehicleModel]
_TASK_LIST = list[_TaskModel]
_ADAPTERS: dict[Any, TypeAdapter] = {}


# ===================================================================== helpers
def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _path(loc: tuple, prefix: str = "") -> str:
    out = prefix
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "top-level"


def _model_at(tp: Any, loc: tuple) -> type[BaseModel] | None:
    """The pydantic model class that holds the last element of ``loc``."""
    for part in loc:
        tp = _unwrap(tp, list_item=isinstance(part, int))
        if isinstance(part, int):
            continue
        if isinstance(tp, type) and issubclass(tp, BaseModel) and part in tp.model_fields:
            tp = tp.model_fields[part].annotation
        else:
            return None
    tp = _unwrap(tp, list_item=False)
    return tp if isinstance(tp, type) and issubclass(tp, BaseModel) else None


def _unwrap(tp: Any, list_item: bool) -> Any:
    while True:
        origin = typing.get_origin(tp)
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if origin is Annotated:
            tp = args[0]
        elif origin in (typing.Union, types.UnionType) and len(args) == 1:
            tp = args[0]
        elif list_item and origin is list:
            return args[0]
        else:
            return tp


def _from_pydantic(err: ValidationError, source: str, root: Any, prefix: str = "") -> ScenarioError:
    """First pydantic error -> ScenarioError with an indexed path and a one-line message."""
    errors = err.errors(include_url=False)
    # A typo shows up as an unknown key *and* as a missing required one: the typo says more.
    first = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc = tuple(first["loc"])
    kind = first["type"]
    msg = first["msg"]
    if kind == "extra_forbidden":
        model = _model_at(root, loc[:-1])
        message = f"unknown field {loc[-1]!r}"
        if model is not None:
            close = difflib.get_close_matches(str(loc[-1]), list(model.model_fields), n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            message += f" ({hint}expected one of {', '.join(model.model_fields)})"
    elif kind == "missing":
        message = "missing (required)"
    elif kind == "value_error":
        message = msg.removeprefix("Value error, ")
    elif kind == "string_pattern_mismatch":
        message = f"must be letters, digits, '.', '_' or '-' (starting with a letter or digit), got {show_value(first['input'])}"
    else:
        message = f"{msg}, got {show_value(first['input'])}"
    return ScenarioError(source, _path(loc, prefix), message)


def _validate(schema: Any, data: Any, source: str, prefix: str) -> Any:
    """Validate ``data`` against a model class or ``list[Model]``; errors -> ScenarioError."""
    adapter = _ADAPTERS.get(schema) or _ADAPTERS.setdefault(schema, TypeAdapter(schema))
    try:
        return adapter.validate_python(data)
    except ValidationError as err:
        raise _from_pydantic(err, source, schema, prefix) from None


def _estimator_names() -> list[str]:
    try:  # imported here: the estimators package sits below scenario but may be absent
        from agvfleet.estimators import names
    except ImportError:
        return list(FALLBACK_ESTIMATORS)
    return list(names())


def _check_estimator(name: str, source: str, field_name: str) -> None:
    known = _estimator_names()
    if name not in known:
        raise ScenarioError(source, field_name, f"unknown estimator {name!r} (expected one of {', '.join(known)})")


def _check_estimator_params(name: str, params: dict, source: str) -> None:
    """The estimator must accept its parameters (names and ranges)."""
    try:
        from agvfleet.estimators import create
    except ImportError:  # pragma: no cover - the package is part of agvfleet
        return
    try:
        create(name, **params)
    except (ValueError, TypeError) as err:
        raise ScenarioError(source, "coordinator.estimator_params", str(err)) from None


# ========================================================= YAML loading
#: The strict loader (agvfleet.yamlio): libyaml's C parser when present, duplicate keys refused.
_Loader = yamlio.Loader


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
    fleet_spec: tuple[VehicleSpec, ...] | _FleetGenerator = field(repr=False, default=())
    task_list: tuple[TaskSpec, ...] = field(repr=False, default=())
    task_generator: _TaskGenerator | None = field(repr=False, default=None)
    events: tuple = field(repr=False, default=())  # agvfleet.events.EventSpec, see agvfleet.scenario_events
    faults: Any = field(repr=False, default=None)  # agvfleet.events.FaultSpec or None
    vehicle_types: dict[str, VehicleType] = field(repr=False, default_factory=dict)

    @property
    def reference_type(self) -> str:
        """The type of the fleet's first AGV: the one the floor is characterised with (known
        without drawing anything)."""
        spec = self.fleet_spec
        if isinstance(spec, _FleetGenerator):
            return spec.type
        return spec[0].type if spec else DEFAULT_TYPE

    def vehicle_type(self, name: str) -> VehicleType:
        """The type ``name``: the scenario's own, else a built-in (KeyError when neither)."""
        found = self.vehicle_types.get(name) or BUILTIN_TYPES.get(name)
        if found is None:
            raise KeyError(name)
        return found

    # ----------------------------------------------------------- expansion
    @property
    def vehicle_ids(self) -> list[str]:
        """AGV ids, known without drawing anything."""
        if isinstance(self.fleet_spec, _FleetGenerator):
            return [f"AGV{i}" for i in range(1, self.fleet_spec.count + 1)]
        return [v.id for v in self.fleet_spec]

    def vehicles(self, rng: np.random.Generator) -> list[VehicleSpec]:
        """The fleet at the start: the explicit list, or the generator drawn with ``rng``.

        Draw order (fixed, so a seed gives one fleet): start nodes, then SoC, then tyre wear.
        """
        spec = self.fleet_spec
        if not isinstance(spec, _FleetGenerator):
            return list(spec)
        n = spec.count
        if spec.at is not None and len(spec.at) == n:
            starts = list(spec.at)
        elif spec.at is not None:
            starts = [spec.at[i] for i in rng.choice(len(spec.at), size=n, replace=False)]
        else:
            parking, ports = _parking_and_ports(self.floor)
            if n <= len(parking):
                starts = [parking[i] for i in rng.choice(len(parking), size=n, replace=False)]
            else:
                starts = [parking[i] for i in rng.permutation(len(parking))]
                starts += [ports[i] for i in rng.choice(len(ports), size=n - len(parking), replace=False)]
        socs = rng.uniform(spec.soc[0], spec.soc[1], size=n)
        wears = rng.uniform(spec.tyre_wear[0], spec.tyre_wear[1], size=n)
        return [VehicleSpec(id=f"AGV{i + 1}", at=str(starts[i]), soc=float(socs[i]), tyre_wear=float(wears[i]),
                            type=spec.type)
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
                out.append(TaskSpec(id=f"G{k}", pickup=ports[i], dropoff=ports[j], release_s=t))
        out.sort(key=lambda task: (task.release_s, _natural_key(task.id)))
        return out

    # ------------------------------------------------------------ overrides
    def with_overrides(self, *, seed: int | None = None, until_s: float | None = None,
                       policy: str | None = None, estimator: str | None = None,
                       traffic: str | None = None) -> "Scenario":
        """A copy with command-line flags applied (flags win over the file).

        Bad values raise :class:`ScenarioError` with field ``--seed``, ``--until``,
        ``--policy`` or ``--estimator``.
        """
        changes: dict[str, Any] = {}
        coord: dict[str, Any] = {}
        if seed is not None:
            if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
                raise ScenarioError(self.source, "--seed", f"must be an integer >= 0, got {seed!r}")
            changes["seed"] = int(seed)
        if until_s is not None:
            if not _is_number(until_s) or not math.isfinite(until_s) or until_s <= 0:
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
        if estimator is not None:
            _check_estimator(estimator, self.source, "--estimator")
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
        data["floor"] = _plain(self.floor_spec)
        spec = self.fleet_spec
        if isinstance(spec, _FleetGenerator):
            fleet: Any = {"count": spec.count, "soc": _range_out(spec.soc), "tyre_wear": _range_out(spec.tyre_wear)}
            if spec.at is not None:
                fleet["at"] = list(spec.at)
            if spec.type != DEFAULT_TYPE:
                fleet["type"] = spec.type
        else:
            fleet = [{"id": v.id, "at": v.at, "soc": v.soc, "tyre_wear": v.tyre_wear,
                      **({"type": v.type} if v.type != DEFAULT_TYPE else {})} for v in spec]
        data["fleet"] = fleet
        if self.vehicle_types:
            data["vehicles"] = {name: t.to_dict() for name, t in self.vehicle_types.items()}
        task_list = [_task_out(t) for t in self.task_list]
        if self.task_generator is not None:
            g = self.task_generator
            data["tasks"] = {"generator": {"rate_per_hour": g.rate_per_hour, "until": g.until_s, "start": g.start_s},
                             "list": task_list}
        else:
            data["tasks"] = task_list
        data["coordinator"] = _plain(dataclasses.asdict(self.coordinator))
        if self.events:  # only when given: a scenario without events keeps its old form (and run ids)
            data["events"] = [_plain(e.spec) for e in self.events]
        if self.faults is not None:
            data["faults"] = {"mtbf_h": self.faults.mtbf_h, "mttr_s": self.faults.mttr_s}
        return data

    def to_yaml(self) -> str:
        """The scenario as YAML text; :func:`load_scenario` reads it back to the same scenario."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None, width=110)


def _natural_key(task_id: str) -> tuple:
    # G2 before G10, so generated ids sort the way they were numbered at equal release times.
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in re.split(r"(\d+)", task_id))


def _range_out(r: tuple[float, float]) -> Any:
    return r[0] if r[0] == r[1] else [r[0], r[1]]


def _task_out(t: TaskSpec) -> dict[str, Any]:
    out: dict[str, Any] = {"id": t.id, "pickup": t.pickup, "dropoff": t.dropoff, "release": t.release_s}
    if t.agv is not None:
        out["agv"] = t.agv
    out["load"] = t.load  # always: a round trip must not turn an empty task (0.0) into the default
    return out


def _plain(value: Any) -> Any:
    """Deep copy into YAML-safe builtins (tuples -> lists, numpy scalars -> Python)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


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
    top = _validate(_ScenarioModel, data, source, "")

    _validate(_FloorModel, top.floor, source, "floor")
    _check_sizes(top.floor, top.fleet, source)
    floor_spec = dict(top.floor)
    if "file" in floor_spec:
        floor, floor_spec = _floor_file(floor_spec, source, base_dir)
    else:
        try:
            floor = ShopFloor.from_spec(_plain(floor_spec),
                                        name=str(floor_spec.get("name") or floor_spec.get("layout") or top.name))
        except FloorError as err:
            raise ScenarioError(source, err.field, err.message) from None
        except (TypeError, ValueError, KeyError) as err:  # shapes floor.py does not anticipate
            raise ScenarioError(source, "floor", f"invalid floor: {err}") from None

    vehicle_types = _parse_vehicle_types(top.vehicles, source)
    fleet_spec = _parse_fleet(top.fleet, floor, source, {**BUILTIN_TYPES, **vehicle_types})
    vehicle_ids = ([f"AGV{i}" for i in range(1, fleet_spec.count + 1)] if isinstance(fleet_spec, _FleetGenerator)
                   else [v.id for v in fleet_spec])
    task_list, task_generator, prefix = _parse_tasks(top.tasks, source)
    _check_tasks(task_list, task_generator, prefix, floor, set(vehicle_ids), source)

    c = top.coordinator
    _check_estimator(c.estimator, source, "coordinator.estimator")
    _check_estimator_params(c.estimator, _plain(c.estimator_params), source)
    coordinator = CoordinatorConfig(
        policy=c.policy, estimator=c.estimator, estimator_params=_plain(c.estimator_params),
        reassign_margin=float(c.reassign_margin), charge_below=float(c.charge_below), batch=c.batch,
        load_s=float(c.load_s), unload_s=float(c.unload_s), traffic=c.traffic, range_aware=c.range_aware,
        reserve_soc=float(c.reserve_soc), charge_to=float(c.charge_to), idle_charge_below=float(c.idle_charge_below),
        confidence_z=float(c.confidence_z))
    if not coordinator.charge_below < coordinator.charge_to:
        raise ScenarioError(source, "coordinator.charge_below",
                            f"must be below charge_to ({coordinator.charge_to}), got {coordinator.charge_below}")
    if not coordinator.reserve_soc < coordinator.charge_to:
        raise ScenarioError(source, "coordinator.reserve_soc",
                            f"must be below charge_to ({coordinator.charge_to}), got {coordinator.reserve_soc}")
    events, faults = (), None
    if top.events is not None or top.faults is not None:
        from agvfleet.scenario_events import parse_events, parse_faults

        events = parse_events(top.events, floor, vehicle_ids, c.traffic, source)
        faults = parse_faults(top.faults, c.traffic, source)
    return Scenario(
        name=top.name, seed=top.seed, until_s=None if top.until is None else float(top.until),
        floor=floor, coordinator=coordinator, source=source, floor_spec=floor_spec,
        fleet_spec=fleet_spec, task_list=tuple(task_list), task_generator=task_generator,
        events=events, faults=faults, vehicle_types=vehicle_types)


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
        if isinstance(count, int) and not isinstance(count, bool) and count > limit:
            raise ScenarioError(source, "fleet.count", f"{count:,} AGVs do not fit on a floor of "
                                f"{'' if known else 'at most '}{limit:,} nodes (a node holds one AGV)")
    elif isinstance(fleet, list) and len(fleet) > limit:
        raise ScenarioError(source, "fleet", f"{len(fleet):,} AGVs do not fit on a floor of "
                            f"{'' if known else 'at most '}{limit:,} nodes (a node holds one AGV)")


def _parse_vehicle_types(raw: dict, source: str) -> dict[str, VehicleType]:
    """``vehicles: {NAME: {...}}`` -> types (the fields the entry leaves out are the paper robot's)."""
    out = {}
    for name, entry in raw.items():
        given = {k: getattr(entry, k) for k in type(entry).model_fields if k in entry.model_fields_set}
        try:
            out[name] = VehicleType.from_spec(name, given)
        except ValueError as err:
            field_name, _, message = str(err).partition(": ")
            raise ScenarioError(source, f"vehicles.{name}.{field_name}", message) from None
        except TypeError as err:  # pragma: no cover - the schema forbids unknown keys
            raise ScenarioError(source, f"vehicles.{name}", str(err)) from None
    return out


def _check_type(name: str | None, types_known: dict[str, VehicleType], field_name: str, source: str) -> str:
    if name is None:
        return DEFAULT_TYPE
    if name not in types_known:
        raise ScenarioError(source, field_name, f"unknown vehicle type {name!r} "
                                                f"(expected one of {', '.join(sorted(types_known))})")
    return name


def _floor_file(spec: dict[str, Any], source: str, base_dir: str | os.PathLike | None) -> tuple[ShopFloor, dict]:
    """``floor: {file, format, <options>}``: the imported floor, and the spec with the file's
    absolute path (so that ``to_yaml`` reads back wherever it is written)."""
    from agvfleet.importers import FloorFileError, load_floor_spec

    others = sorted(set(spec) & {"layout", "nodes", "arcs"})
    if others:
        raise ScenarioError(source, f"floor.{others[0]}", "a floor from a file cannot also have layout, nodes or arcs")
    try:
        floor, path = load_floor_spec(_plain(spec), base_dir)
    except FloorFileError as err:
        if err.option:
            raise ScenarioError(source, f"floor.{err.field}", f"{err.message} ({err.source})") from None
        raise ScenarioError(err.source, err.field, err.message) from None
    return floor, {**spec, "file": path}


def _parse_fleet(raw: Any, floor: ShopFloor, source: str,
                 types_known: dict[str, VehicleType]) -> tuple[VehicleSpec, ...] | _FleetGenerator:
    g = floor.graph
    n_nodes = g.number_of_nodes()
    if isinstance(raw, (list, tuple)):
        if not raw:
            raise ScenarioError(source, "fleet", "the fleet is empty (give at least one AGV)")
        entries = _validate(_VEHICLE_LIST, list(raw), source, "fleet")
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
            _check_start(can_start, floor, v.at, f"fleet[{i}].at", source)
            kind = _check_type(v.type, types_known, f"fleet[{i}].type", source)
            out.append(VehicleSpec(id=v.id, at=v.at, soc=float(v.soc), tyre_wear=float(v.tyre_wear), type=kind))
        return tuple(out)
    if isinstance(raw, dict):
        gen = _validate(_FleetGeneratorModel, raw, source, "fleet")
        can_start = _can_start(floor)
        if gen.at is not None:
            seen: set[str] = set()
            for i, node in enumerate(gen.at):
                if node not in g:
                    raise ScenarioError(source, f"fleet.at[{i}]", f"unknown node {node!r}")
                if node in seen:
                    raise ScenarioError(source, f"fleet.at[{i}]", f"node {node!r} listed twice (a node holds one AGV)")
                seen.add(node)
                _check_start(can_start, floor, node, f"fleet.at[{i}]", source)
            if len(gen.at) < gen.count:
                raise ScenarioError(source, "fleet.at", f"{len(gen.at)} start nodes for {gen.count} AGVs (a node holds one AGV)")
        else:
            if gen.count > len(can_start):
                where = "" if len(can_start) == n_nodes else f" ({len(can_start)} of them can reach a port)"
                raise ScenarioError(source, "fleet.count",
                                    f"{gen.count} AGVs do not fit on a floor of {n_nodes} nodes{where} (a node holds one AGV)")
        return _FleetGenerator(count=gen.count, soc=gen.soc, tyre_wear=gen.tyre_wear,
                               at=None if gen.at is None else tuple(gen.at),
                               type=_check_type(gen.type, types_known, "fleet.type", source))
    raise ScenarioError(source, "fleet", f"must be a list of AGVs or a generator mapping {{count, soc, ...}}, got {show_value(raw)}")


def _can_start(floor: ShopFloor) -> set[str]:
    """Nodes an AGV may start on: those from which a port can be reached (all, without ports)."""
    if not floor.ports:
        return set(floor.graph.nodes)
    # Ports are mutually reachable (floor validation), so reaching one port reaches all.
    return floor.reaching(floor.ports[0])


def _parking_and_ports(floor: ShopFloor) -> tuple[list[str], list[str]]:
    """Start-node pools for a generated fleet, in graph order: non-port nodes first, then ports."""
    can_start = _can_start(floor)
    parking = [n for n, d in floor.graph.nodes(data=True) if d["kind"] != "port" and n in can_start]
    return parking, [p for p in floor.ports if p in can_start]


def _check_start(can_start: set[str], floor: ShopFloor, node: str, field_name: str, source: str) -> None:
    if node not in can_start:
        raise ScenarioError(source, field_name, f"an AGV at {node!r} could never reach a port")


def _parse_tasks(raw: Any, source: str) -> tuple[list[TaskSpec], _TaskGenerator | None, str]:
    if raw is None:
        return [], None, "tasks"
    if isinstance(raw, (list, tuple)):
        entries, gen, prefix = _validate(_TASK_LIST, list(raw), source, "tasks"), None, "tasks"
    elif isinstance(raw, dict):
        mapping = _validate(_TasksMappingModel, raw, source, "tasks")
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
        generator = _TaskGenerator(rate_per_hour=float(gen.rate_per_hour), until_s=float(gen.until),
                                   start_s=float(gen.start))
    tasks = [TaskSpec(id=t.id, pickup=t.pickup, dropoff=t.dropoff, release_s=float(t.release), agv=t.agv,
                      load=float(t.load))
             for t in entries]
    return tasks, generator, prefix


def _check_tasks(tasks: list[TaskSpec], generator: _TaskGenerator | None, prefix: str, floor: ShopFloor,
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
        if t.pickup == t.dropoff:
            raise ScenarioError(source, f"{here}.dropoff", f"same as the pickup {t.pickup!r}")
        if not _reachable(g, t.pickup, t.dropoff):
            raise ScenarioError(source, f"{here}.dropoff", f"{t.dropoff!r} cannot be reached from the pickup {t.pickup!r}")
        if t.agv is not None and t.agv not in vehicle_ids:
            raise ScenarioError(source, f"{here}.agv", f"pinned to unknown AGV {t.agv!r} (the fleet has {_id_list(vehicle_ids)})")


def _reachable(graph: nx.DiGraph, pickup: str, dropoff: str) -> bool:
    """True when ``dropoff`` can be reached from ``pickup`` on the directed floor graph.

    >>> g = nx.DiGraph([("A", "B")])
    >>> _reachable(g, "A", "B"), _reachable(g, "B", "A")
    (True, False)
    """
    return nx.has_path(graph, pickup, dropoff)


def _id_list(ids: set[str]) -> str:
    ordered = sorted(ids, key=_natural_key)
    return ", ".join(ordered[:8]) + (", ..." if len(ordered) > 8 else "")


# ================================================================ entry points
def load_scenario(path: str | os.PathLike) -> Scenario:
    """Read and validate a scenario file; every problem raises :class:`ScenarioError`."""
    source = os.fspath(path)
    try:  # a regular file of at most MAX_SCENARIO_BYTES; a FIFO or a device is refused at once
        raw = read_regular(path, MAX_SCENARIO_BYTES)
    except FileNotFoundError:
        raise ScenarioError(source, "file", "no such file") from None
    except InputFileError as err:
        message = "is a directory, not a scenario file" if str(err).startswith("is a directory") else str(err)
        raise ScenarioError(source, "file", message) from None
    except OSError as err:
        raise ScenarioError(source, "file", f"cannot read: {err.strerror or err}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(source, "file", f"not UTF-8 text (byte {err.start})") from None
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
