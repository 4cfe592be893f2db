"""The typed parts of a validated scenario, its error, and its limits.

What :func:`agvfleet.scenario.parse_scenario` builds from a scenario file: one
:class:`VehicleSpec` per AGV (or a :class:`FleetGenerator`), one :class:`TaskSpec` per task
(and a :class:`TaskGenerator`), the :class:`CoordinatorConfig`. Their defaults are the file's
defaults (the pydantic schema in :mod:`agvfleet.scenario_schema` reads them from here).
Units: cm, seconds, state of charge (SoC) in [0, 1].

>>> default_of(CoordinatorConfig, "reassign_margin"), default_of(TaskSpec, "load")
(0.1, 0.5)
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agvfleet.physics import CHARGE_TO, DEFAULT_PAYLOAD
from agvfleet.traffic import TRAFFIC_RULES
from agvfleet.vehicles import DEFAULT_TYPE

__all__ = ["ScenarioError", "VehicleSpec", "TaskSpec", "CoordinatorConfig", "FleetGenerator", "TaskGenerator",
           "MAX_GENERATED_TASKS", "MAX_TIME_S", "default_of", "plain", "natural_key"]

#: Upper bound on the expected number of generated tasks (guards against a typo
#: such as ``rate_per_hour: 1e9`` filling the memory).
MAX_GENERATED_TASKS = 1_000_000
#: Upper bound on every time in a scenario (s): about 32 years of simulated operation,
#: where a double still resolves 0.2 microseconds (guards against ``until: 1e300``).
MAX_TIME_S = 1e9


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

    def __reduce__(self):  # rebuilt from its parts in the process a sweep's worker sends it to
        return type(self), (self.source, self.field, self.message)


# ============================================================ public records
@dataclass(frozen=True)
class VehicleSpec:
    """One AGV at the start: ``id``, start node ``at``, ``soc`` in [0, 1], ``tyre_wear`` in [0, 1),
    its vehicle ``type`` (a name in the scenario's ``vehicles`` or :data:`agvfleet.vehicles.BUILTIN_TYPES`)
    and its pack's state of health ``battery_health`` in (0, 1] (:class:`agvfleet.physics.Battery`)."""

    id: str
    at: str
    soc: float = 1.0
    tyre_wear: float = 0.0
    type: str = DEFAULT_TYPE
    battery_health: float = 1.0


@dataclass(frozen=True)
class TaskSpec:
    """One transport task: carry from port ``pickup`` to port ``dropoff``, released at
    ``release_s`` seconds; ``agv`` pins it to that vehicle (None: the coordinator chooses);
    ``load`` is the payload fraction carried (0 = empty, 1 = rated payload)."""

    id: str
    pickup: str
    dropoff: str
    release_s: float = 0.0
    agv: str | None = None
    load: float = DEFAULT_PAYLOAD


@dataclass(frozen=True)
class CoordinatorConfig:
    """How the coordinator decides.

    Parameters
    ----------
    policy : str
        Cost policy, one of :data:`agvfleet.scenario.POLICIES`.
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
    charge_enough : float or None
        Sufficiently charged (openTCS's "sufficiently recharged" level): a charging AGV the L1
        believes at or above this SoC is taken off its charger when a task waits that no idle AGV
        took and its range fits, or when another AGV below it queues for a charger. In
        (``charge_below``, ``charge_to``); None (default): it charges to its stop.
    confidence_z : float
        Confidence-aware re-assignment (``estimated``): the margin grows by this many standard
        deviations of the two AGVs' condition factors (default 0: off).
    switch_needs_report : bool
        Re-assignment (``estimated``) moves a task only to an AGV with a report of its own: before
        it, an AGV's costs are only its type's reference (default False: the paper's rule, which
        also moves tasks to AGVs not seen drive yet).
    fleet_prior : bool
        ``estimated``: an AGV not seen drive yet is believed at its type's reference times what
        the fleet's reports say its type costs at its reported SoC
        (:class:`agvfleet.estimators.fleet_curve.FleetCurve`); False: at its type's reference.
    lanes : str
        Soft one-way lanes for the ``pibt`` rule (:mod:`agvfleet.traffic.lanes`): ``none``
        (the default) or ``alternating`` (rows and columns of the floor's lattice alternate
        direction).
    lane_factor : float
        With lanes, an arc driven against its lane costs this many times its traffic cost in
        the rule's cost-to-go fields (> 1; default 30).
    admission : str
        ``auto`` (the default): under ``pibt``, on a floor without its guarantee, new tasks go
        only to as many AGVs at once as the floor circulates without jams, a cap the watchdog
        cuts on jams and raises when calm (:mod:`agvfleet.traffic.admission`); ``none``: no cap.
    port_cap : str or int
        At most so many AGVs bound for one port at once (to load, or loaded to unload there): ``auto``
        (the default) half the nodes within two arcs of the port, under ``pibt`` on a floor
        without its guarantee; ``always`` the same on every floor; a whole number: that many
        for every port; ``none``: no cap (:mod:`agvfleet.traffic.admission`).
    dwell : str
        Where an idle AGV with nothing to do waits (:mod:`agvfleet.dwell`): ``none`` (the
        default) where it stopped; ``cover``: the L1 sends it to the spot from which the idle
        fleet, on the L1's costs, answers the next task soonest.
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
    charge_enough: float | None = None
    confidence_z: float = 0.0
    switch_needs_report: bool = False
    fleet_prior: bool = True
    lanes: str = "none"
    lane_factor: float = 30.0
    admission: str = "auto"
    port_cap: str | int = "auto"
    dwell: str = "none"


@dataclass(frozen=True)
class FleetGenerator:
    """A fleet drawn at the start: ``count`` AGVs, SoC, tyre wear and battery health uniform in
    their (lo, hi), on the start nodes ``at`` (None: drawn from the floor), all of vehicle ``type``."""

    count: int
    soc: tuple[float, float]
    tyre_wear: tuple[float, float]
    at: tuple[str, ...] | None
    type: str = DEFAULT_TYPE
    battery_health: tuple[float, float] = (1.0, 1.0)

    def ids(self) -> list[str]:
        """The generated AGV ids, ``AGV1`` .. ``AGV{count}``."""
        return [f"AGV{i}" for i in range(1, self.count + 1)]


@dataclass(frozen=True)
class TaskGenerator:
    """Poisson task arrivals: ``rate_per_hour`` in [``start_s``, ``until_s``) s, each carrying
    payload fraction ``load``."""

    rate_per_hour: float
    until_s: float
    start_s: float
    load: float = DEFAULT_PAYLOAD


def default_of(record: type, name: str) -> Any:
    """The default of the dataclass ``record``'s field ``name`` (a factory's fresh value)."""
    found = next(f for f in dataclasses.fields(record) if f.name == name)
    return found.default_factory() if found.default is dataclasses.MISSING else found.default  # type: ignore[misc]


def natural_key(task_id: str) -> tuple:
    """Sort key for ids: G2 before G10, so generated ids sort the way they were numbered."""
    return tuple((0, int(p), "") if p.isdecimal() else (1, 0, p) for p in re.split(r"(\d+)", task_id))


def plain(value: Any) -> Any:
    """Deep copy into YAML-safe builtins (tuples -> lists, numpy scalars -> Python)."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
