"""The scenario file's schema: pydantic models (strict, unknown keys refused) and their errors.

Shapes, types, ranges and defaults of every section; the checks against the floor and the
fleet are in :mod:`agvfleet.scenario_parse`. Defaults are read from the records in
:mod:`agvfleet.scenario_config`, so each is written once. The model classes keep their
``_...Model`` names: pydantic prints them in some errors ("instance of _CoordinatorModel").

>>> validate(_TaskModel, {"id": "T1", "pickup": "P5", "dropoff": "P16"}, "demo.yaml", "tasks[0]").load
0.5
>>> validate(_TaskModel, {"id": "T1", "pickup": "P5", "dropof": "P16"}, "demo.yaml", "tasks[0]")
Traceback (most recent call last):
...
agvfleet.scenario_config.ScenarioError: demo.yaml: tasks[0].dropof: unknown field 'dropof' (did you mean 'dropoff'? expected one of id, pickup, dropoff, release, agv, load)
"""

from __future__ import annotations

import difflib
import math
import types
import typing
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter, ValidationError

from agvfleet.checks import is_number, is_whole
from agvfleet.dwell import DWELL_RULES
from agvfleet.floor import show_value
from agvfleet.importers import FORMATS as FLOOR_FORMATS
from agvfleet.scenario_config import (MAX_TIME_S, CoordinatorConfig, ScenarioError, TaskSpec, VehicleSpec,
                                      default_of)
from agvfleet.policies import POLICIES
from agvfleet.traffic import TRAFFIC_RULES
from agvfleet.traffic.admission import ADMISSION_MODES, PORT_CAP_MODES
from agvfleet.traffic.lanes import LANE_LAYOUTS

__all__ = ["Id", "StrictModel", "validate", "error_from_pydantic"]

_NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"

def _as_id(value: Any) -> Any:
    # YAML reads `at: 7` as an int; ids are text, so accept ints and keep everything else
    # for the strict str check (which rejects bool, float, lists ...).
    if is_whole(value):
        return str(value)
    if isinstance(value, str) and not value.strip():
        raise ValueError("an id cannot be empty")
    return value


Id = Annotated[str, BeforeValidator(_as_id)]


def _range(lo_bound: float, hi_bound: float, hi_open: bool = False, lo_open: bool = False):
    """Before-validator for ``number`` or ``[lo, hi]`` within bounds -> (lo, hi)."""
    hi_text = f"< {hi_bound}" if hi_open else f"<= {hi_bound}"
    lo_text = f"{lo_bound} <" if lo_open else f"{lo_bound} <="

    def check(value: Any) -> tuple[float, float]:
        try:
            if is_number(value):
                lo = hi = float(value)
            elif isinstance(value, (list, tuple)) and len(value) == 2 and all(is_number(v) for v in value):
                lo, hi = float(value[0]), float(value[1])
            else:
                raise ValueError(f"must be a number or a range [lo, hi], got {show_value(value)}")
        except OverflowError:
            raise ValueError(f"must be finite, got {show_value(value)}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"must be finite, got {value!r}")
        if lo > hi:
            raise ValueError(f"range [lo, hi] needs lo <= hi, got {value!r}")
        if lo < lo_bound or hi > hi_bound or (hi_open and hi >= hi_bound) or (lo_open and lo <= lo_bound):
            raise ValueError(f"must lie in {lo_text} value {hi_text}, got {value!r}")
        return (lo, hi)

    return BeforeValidator(check)


def _port_cap(value: Any) -> str | int:
    """``coordinator.port_cap``: one of PORT_CAP_MODES, or a whole number of AGVs >= 1."""
    if isinstance(value, str) and value in PORT_CAP_MODES:
        return value
    if is_whole(value) and 1 <= value <= 1_000_000:
        return int(value)
    raise ValueError(f"must be {', '.join(PORT_CAP_MODES)} or a whole number of AGVs from 1 to 1000000, "
                     f"got {show_value(value)}")


#: The coordinator's defaults (CoordinatorConfig's) and the file's defaults for an AGV and a task.
_COORDINATOR = CoordinatorConfig()
_SOC = default_of(VehicleSpec, "soc")
_TYRE_WEAR = default_of(VehicleSpec, "tyre_wear")
_HEALTH = default_of(VehicleSpec, "battery_health")


class StrictModel(BaseModel):
    # strict: a string is never a number ("0.5" is an error, not 0.5); ints pass as floats.
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class _VehicleModel(StrictModel):
    id: Id
    at: Id
    soc: float = Field(_SOC, ge=0.0, le=1.0)
    tyre_wear: float = Field(_TYRE_WEAR, ge=0.0, lt=1.0)
    type: Id | None = None  # a vehicle type: a key of ``vehicles`` or a built-in one
    battery_health: float = Field(_HEALTH, gt=0.0, le=1.0)


class _FleetGeneratorModel(StrictModel):
    count: int = Field(ge=1)
    soc: Annotated[tuple[float, float], _range(0.0, 1.0)] = (_SOC, _SOC)
    tyre_wear: Annotated[tuple[float, float], _range(0.0, 1.0, hi_open=True)] = (_TYRE_WEAR, _TYRE_WEAR)
    at: list[Id] | None = None
    type: Id | None = None
    battery_health: Annotated[tuple[float, float], _range(0.0, 1.0, lo_open=True)] = (_HEALTH, _HEALTH)


class _VehicleTypeModel(StrictModel):
    """A vehicle type's datasheet (agvfleet.vehicles.VehicleType checks how the fields agree)."""

    battery_mah: float = Field(None, gt=0.0, le=1e7)
    cells: int = Field(None, ge=1, le=1000)
    nominal_v: float = Field(None, gt=0.0, le=1200.0)
    max_speed_cm_s: float = Field(None, gt=0.0)
    payload_kg: float = Field(None, ge=0.0, le=1e5)
    idle_current_a: float = Field(None, gt=0.0, le=1e4)
    drive_current_a: float = Field(None, gt=0.0, le=1e4)
    charge_c_rate: float = Field(None, gt=0.0, le=10.0)


class _TaskModel(StrictModel):
    id: Id
    pickup: Id
    dropoff: Id
    release: float = Field(default_of(TaskSpec, "release_s"), ge=0.0, le=MAX_TIME_S)
    agv: Id | None = default_of(TaskSpec, "agv")
    load: float = Field(default_of(TaskSpec, "load"), ge=0.0, le=1.0)  # payload fraction


class _TaskGeneratorModel(StrictModel):
    rate_per_hour: float = Field(gt=0.0)
    until: float = Field(gt=0.0, le=MAX_TIME_S)
    start: float = Field(0.0, ge=0.0, le=MAX_TIME_S)
    load: float = Field(default_of(TaskSpec, "load"), ge=0.0, le=1.0)  # payload fraction of each task


class _TasksMappingModel(StrictModel):
    generator: _TaskGeneratorModel | None = None
    list: typing.List[_TaskModel] = []  # noqa: UP006 - the field is called `list`


class _FloorModel(StrictModel):
    # Shape only; ShopFloor.from_spec checks nodes and arcs, agvfleet.importers a file's options.
    layout: str | None = None
    name: str | None = None
    nodes: list[dict[str, Any]] | None = None
    arcs: list[dict[str, Any]] | None = None
    file: str | None = None
    format: Literal[FLOOR_FORMATS] | None = None
    level: Id | None = None
    graph: int | None = Field(None, ge=0)
    cell_cm: float | None = Field(None, gt=0.0, le=1e6)
    ports: int | list[Id] | None = None
    chargers: int | list[Id] | None = None
    skip_locked: bool | None = None


class _CoordinatorModel(StrictModel):
    """``coordinator:``; the defaults are :class:`CoordinatorConfig`'s (a test holds that every field is here)."""

    policy: Literal[POLICIES] = _COORDINATOR.policy
    estimator: str = _COORDINATOR.estimator
    estimator_params: dict[str, Any] = _COORDINATOR.estimator_params
    reassign_margin: float = Field(_COORDINATOR.reassign_margin, ge=0.0, lt=1.0)  # a fraction of the cost
    # below charge_to (checked), else charging never ends
    charge_below: float = Field(_COORDINATOR.charge_below, ge=0.0, lt=1.0)
    batch: bool = _COORDINATOR.batch
    load_s: float = Field(_COORDINATOR.load_s, ge=0.0, le=MAX_TIME_S)
    unload_s: float = Field(_COORDINATOR.unload_s, ge=0.0, le=MAX_TIME_S)
    traffic: Literal[TRAFFIC_RULES] = _COORDINATOR.traffic
    range_aware: bool = _COORDINATOR.range_aware
    reserve_soc: float = Field(_COORDINATOR.reserve_soc, ge=0.0, lt=1.0)
    charge_to: float = Field(_COORDINATOR.charge_to, gt=0.0, le=1.0)
    idle_charge_below: float = Field(_COORDINATOR.idle_charge_below, ge=0.0, le=1.0)
    charge_enough: float | None = Field(_COORDINATOR.charge_enough, gt=0.0, le=1.0)
    confidence_z: float = Field(_COORDINATOR.confidence_z, ge=0.0, le=10.0)
    switch_needs_report: bool = _COORDINATOR.switch_needs_report
    fleet_prior: bool = _COORDINATOR.fleet_prior
    lanes: Literal[LANE_LAYOUTS] = _COORDINATOR.lanes
    lane_factor: float = Field(_COORDINATOR.lane_factor, gt=1.0, le=1e6)
    admission: Literal[ADMISSION_MODES] = _COORDINATOR.admission
    port_cap: Annotated[str | int, BeforeValidator(_port_cap)] = _COORDINATOR.port_cap
    dwell: Literal[DWELL_RULES] = _COORDINATOR.dwell


class _ScenarioModel(StrictModel):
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


_VEHICLE_LIST = list[_VehicleModel]
_TASK_LIST = list[_TaskModel]
_ADAPTERS: dict[Any, TypeAdapter] = {}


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


def error_from_pydantic(err: ValidationError, source: str, root: Any, prefix: str = "") -> ScenarioError:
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


def validate(schema: Any, data: Any, source: str, prefix: str) -> Any:
    """Validate ``data`` against a model class or ``list[Model]``; errors -> ScenarioError."""
    adapter = _ADAPTERS.get(schema) or _ADAPTERS.setdefault(schema, TypeAdapter(schema))
    try:
        return adapter.validate_python(data)
    except ValidationError as err:
        raise error_from_pydantic(err, source, schema, prefix) from None

