"""Ground-truth physics of one AGV on one arc: the cost parameter C(t, e, b, f, o).

This module is the only place that knows the true traversal time of an arc
(:mod:`agvfleet.commissioning` repeats :meth:`Physics.drive` elementwise, to the bit, for
the one-time characterisation of a floor). It models a small differential-drive AGV powered by a pack of four AA NiMH cells
(Eneloop-like, 1900 mAh) through an H-bridge driving two geared DC motors, with a
speed loop on the micro-controller (the paper's L0.0).

Battery (:class:`Battery`)
--------------------------
Cell voltage under a typical load (about 1 A = 0.5 C) as a function of the charge
state of charge ``soc`` in [0, 1]::

    V_cell(soc) = V_p + S_p (soc - 1/2) + A_e exp(-(1 - soc)/w_e) - A_k exp(-soc/w_k)

with V_p = 1.21 V (plateau), S_p = 0.03 V (plateau slope), A_e = 0.17 V, w_e = 0.04
(the steep early fall: high right off the charger, gone after ~10 % of the charge),
w_k = 0.025 (the knee) and A_k chosen so that V_cell(0) = 1.0 V, the cut-off. The
pack voltage is 4 V_cell (5.58 V full, 4.84 V mid-plateau, 4.0 V cut-off). ``Battery.empty`` is the
cut-off: soc <= 0, i.e. voltage at/below 4.0 V; the AGV halts there.

Two battery readings, reconciled on purpose (lead's decision):

* ``bat.soc`` -- the *charge* state of charge, what scenarios set and what a
  coulomb counter reports;
* ``bat.level`` -- the *voltage gauge*, linear in the loaded pack voltage between
  full (1) and cut-off (0). This is what the paper's Table I calls "battery level".

Because NiMH voltage is flat over most of the charge, the gauge runs from 1.0 to
about 0.6 within the first ~10 % of the charge, then creeps from 0.57 to 0.50 over
the plateau (soc 0.85 -> 0.15) and drops to 0 in the knee. Hence traversal time
against the *charge* is flat over a long span (Experiment I's C0) while traversal
time against the *gauge level* rises steadily from 100 % to 50 % (Table I): both
from one model. ``Battery.soc_at_level(level)`` inverts the gauge.

Charging: the charger adds ``charge_c_rate`` C (default 0.5 C, i.e. 2 h for a full
charge) -- ``charge_rate_per_s = charge_c_rate / 3600`` of the capacity per second.

Ageing: a pack's state of health ``health`` in (0, 1] is the share of its rated capacity it
still holds (a pack is commonly replaced at 0.8; a pair of AA NiMH cells cycled at full depth
kept 0.75 after 200 cycles and 0.63 after 1,000, batteryblog.ca's Sanyo HR-AU test), and as
it fades its cells' impedance rises (electrolyte dry-out, the commonest failure of NiMH cells:
Young & Yasuoka, Batteries 2016, 2(1), 3). The model: the SoC counts the capacity held, so an
aged pack's SoC falls ``1 / health`` times as fast for the same charge drawn (and the charger,
sized for the rated capacity, fills it as much faster); its internal resistance grows by
``CELLS x CELL_RESISTANCE_OHM x (1 - health) / (1 - END_OF_LIFE_HEALTH)`` (an assumption: a
new cell's 30 mOhm doubled at 0.8), which sags the voltage the motors see by that times the
current drawn (for another vehicle type, at the same share of its nominal draw: its pack is the
paper's curve, scaled). On the plateau the drive has about 1 V of headroom above ``v_drop + R_motor I_m``,
so a pack at 0.8 drives about 11 % slower than a new one, at 0.6 about 22 %. The voltage
gauge (``level``) reads the curve at the typical load, whatever the health.

Drive (:class:`Physics`)
------------------------
A DC motor behind a bipolar H-bridge, with a speed loop that saturates at
``v_max``. Rolling-resistance (torque) current of the motors, A::

    I_m = i_roll * f * (1 + wear_gain * b) * (1 + load_gain * load)

f = floor surface friction factor (1.0 = reference floor), b = tyre wear in [0, 1),
load = payload fraction in [0, 1]. Cruise speed, cm/s::

    v = min(v_max, k_v * (V_pack(soc) - v_drop - R_motor * I_m) / (1 + w)),
    w = warmup_gain * exp(-t_d / warmup_tau_s)

v_drop = bridge saturation voltage, R_motor = winding + wiring resistance, so the
voltage lost grows with friction: that is why the rough arc 516 slows down faster
with a falling battery than the smooth arc 912. w is the drivetrain warm-up: cold
gearbox grease adds a viscous drag torque proportional to speed (its current
c v through R_motor gives the 1 / (1 + w) with w = k_v R_motor c), fading with the
vehicle's driven time t_d since a cold start; it gives Experiment I's early fall.
Expected traversal time, the cost parameter::

    C = overhead + length / v + obstacle_s

(overhead = start, stop and port alignment; obstacle_s = waiting for an obstacle
to clear, motors off). If v <= 0 the motors stall and C = inf. Observed time::

    t = (overhead + length / v) * exp(sigma z - sigma^2 / 2) + obstacle_s,  z ~ N(0, 1)

drawn from the ``rng`` passed in (multiplicative lognormal noise, mean 1,
sigma = 3 %). Charge drawn, A s::

    Q = (i_idle + I_m + w v / (k_v R_motor)) * t_motion + i_idle * obstacle_s

(i_idle = the on-board computer and sensors; the obstacle wait is taken at the
start of the arc). So energy per arc grows with length, friction, wear and load.
When Q exceeds the remaining charge the AGV halts mid-arc at cut-off
(``ArcDrive.completed`` False, ``duration_s`` = time until the halt, ``fraction`` =
share of the motion done, soc = 0, ``bat.empty``). A stalled AGV (v <= 0: too much
friction or load for the voltage left) stays on the arc, drains at i_idle + I_m
until cut-off and halts there (fraction 0). The speed is evaluated at the voltage
at the start of the arc (an arc uses ~1/2400 of the charge). Tyre wear grows with
distance: b += wear_per_cm * length * f * (1 - b).

Operating envelope with the defaults (warm, new tyres, mid-plateau): 17 cm/s on the
reference floor, 9 cm/s with rated payload on the rough region. The motors stall on
the plateau when f * (1 + 0.3 b) * (1 + 0.2 load) exceeds about 1.55 (e.g. a floor
with f = 2); the cold drag alone never stalls them, it only slows them down.

With the defaults, one AGV driving arc 516 from full charge (cold) until halt makes
about 2440 traversals (about 1 A, 2.7 s each; 1900 mAh = 6840 A s; realistic
capacity, no scaling), and the halt happens (``bat.empty``).

Calibration to Table I
----------------------
The drive parameters (overhead, top speed, speed per volt) and the paper map's surfaces
are fitted to the paper's Table I; the fit, its residuals and the hand-set parameters
(warm-up, noise, wear, load) are described in :mod:`agvfleet.paper`
(``fit_table1``, ``table1_comparison``; ``python -m agvfleet.physics`` prints the
comparison). The Euclidean heuristic the paper compares against is not physics: it is
``agvfleet.floor.heuristic_time_s``.

Example
-------
>>> import numpy as np
>>> from agvfleet.floor import PAPER_MAP_SURFACES
>>> veh = Vehicle(battery=Battery(1.0), driven_s=math.inf)
>>> round(DEFAULT_PHYSICS.expected_traversal_s(veh, 30.0, PAPER_MAP_SURFACES["rough"]), 2)
1.73
>>> d = DEFAULT_PHYSICS.drive(veh, 30.0, 1.0, np.random.default_rng(0))
>>> d.completed, d.soc_end < d.soc_start
(True, True)
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from agvfleet.checks import is_whole
from agvfleet.domain import DEFAULT_PAYLOAD  # one definition, shared with the controller

#: A charger (L0) stops charging at this SoC; the AGV then goes back to work.
CHARGE_TO = 0.95

__all__ = [
    "Battery", "Vehicle", "PhysicsParams", "Physics", "ArcDrive", "StandardNormals", "DEFAULT_PHYSICS",
    "CHARGE_TO", "DEFAULT_PAYLOAD",
]


def _check_number(name: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or math.isnan(value):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


# ------------------------------------------------------------------ battery
class Battery:
    """A pack of four AA NiMH cells (Eneloop-like).

    Parameters
    ----------
    soc : float
        Charge state of charge, fraction of capacity remaining in [0, 1].
    capacity_mah : float
        Capacity in mAh (default 1900, an Eneloop AA's minimum rating).
    charge_c_rate : float
        Charger current as a multiple of the rated capacity per hour (default 0.5 C).
    health : float
        State of health in (0, 1]: the share of the rated capacity the pack still holds
        (default 1, new); its internal resistance grows as it falls (module docstring).

    The voltage curve (module docstring) is a class property, so
    :meth:`soc_at_level` is a classmethod.
    """

    CELLS = 4
    CELL_CUTOFF_V = 1.0
    CELL_PLATEAU_V = 1.21
    PLATEAU_SLOPE_V = 0.03
    EARLY_DROP_V = 0.17
    EARLY_WIDTH = 0.04
    KNEE_WIDTH = 0.025
    CELL_RESISTANCE_OHM = 0.03
    END_OF_LIFE_HEALTH = 0.8

    __slots__ = ("soc", "capacity_mah", "charge_c_rate", "health", "extra_resistance_ohm")

    def __init__(self, soc: float = 1.0, capacity_mah: float = 1900.0, charge_c_rate: float = 0.5,
                 health: float = 1.0):
        soc = _check_number("soc", soc)
        if not 0.0 <= soc <= 1.0:
            raise ValueError(f"soc must be in [0, 1], got {soc!r}")
        capacity_mah = _check_number("capacity_mah", capacity_mah)
        if not (capacity_mah > 0 and math.isfinite(capacity_mah)):
            raise ValueError(f"capacity_mah must be a positive finite number, got {capacity_mah!r}")
        charge_c_rate = _check_number("charge_c_rate", charge_c_rate)
        if not (charge_c_rate > 0 and math.isfinite(charge_c_rate)):
            raise ValueError(f"charge_c_rate must be a positive finite number, got {charge_c_rate!r}")
        health = _check_number("health", health)
        if not 0.0 < health <= 1.0:
            raise ValueError(f"health must be in (0, 1], got {health!r}")
        self.soc = soc
        self.capacity_mah = capacity_mah
        self.charge_c_rate = charge_c_rate
        self.health = health
        #: internal resistance the pack has gained with age, ohm (0 when new)
        self.extra_resistance_ohm = (self.CELLS * self.CELL_RESISTANCE_OHM * (1.0 - health)
                                     / (1.0 - self.END_OF_LIFE_HEALTH))

    # -- the curve
    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._derive_curve()

    @classmethod
    def _derive_curve(cls) -> None:
        """Pre-compute the knee drop, full and cut-off voltages from the class constants
        (call again after changing a constant on an existing class)."""
        # knee drop chosen so that the cell voltage at soc = 0 is exactly the cut-off
        at_zero = (cls.CELL_PLATEAU_V - 0.5 * cls.PLATEAU_SLOPE_V
                   + cls.EARLY_DROP_V * math.exp(-1.0 / cls.EARLY_WIDTH))
        cls._KNEE_DROP_V = at_zero - cls.CELL_CUTOFF_V
        if cls._KNEE_DROP_V <= 0:
            raise ValueError(f"battery curve: plateau end {at_zero!r} V must lie above the cut-off {cls.CELL_CUTOFF_V!r} V")
        cls._CUTOFF_PACK_V = cls.CELLS * cls.CELL_CUTOFF_V
        cls._FULL_PACK_V = cls.pack_voltage_at(1.0)
        cls._GAUGE_SPAN_V = cls._FULL_PACK_V - cls._CUTOFF_PACK_V

    @classmethod
    def pack_voltage_at(cls, soc: float) -> float:
        """Loaded pack voltage (V) at charge state ``soc``."""
        cell = (cls.CELL_PLATEAU_V + cls.PLATEAU_SLOPE_V * (soc - 0.5)
                + cls.EARLY_DROP_V * math.exp((soc - 1.0) / cls.EARLY_WIDTH)
                - cls._KNEE_DROP_V * math.exp(-soc / cls.KNEE_WIDTH))
        return cls.CELLS * cell

    @classmethod
    def full_voltage_v(cls) -> float:
        """Loaded pack voltage at full charge, V (gauge level 1)."""
        return cls._FULL_PACK_V

    @classmethod
    def cutoff_voltage_v(cls) -> float:
        """Pack cut-off voltage, V (gauge level 0; the AGV halts)."""
        return cls._CUTOFF_PACK_V

    @classmethod
    def level_at(cls, soc: float) -> float:
        """Voltage-gauge level in [0, 1] at charge state ``soc``."""
        return (cls.pack_voltage_at(soc) - cls._CUTOFF_PACK_V) / cls._GAUGE_SPAN_V

    @classmethod
    def soc_at_level(cls, level: float) -> float:
        """The charge SoC at which the voltage gauge reads ``level`` (inverse of ``level``).

        >>> round(Battery.level_at(Battery.soc_at_level(0.7)), 9)
        0.7
        """
        level = _check_number("level", level)
        if not 0.0 <= level <= 1.0:
            raise ValueError(f"level must be in [0, 1], got {level!r}")
        lo, hi = 0.0, 1.0
        for _ in range(60):  # bisection: the curve is strictly increasing, 2^-60 resolution
            mid = 0.5 * (lo + hi)
            if cls.level_at(mid) < level:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    # -- the state
    @property
    def voltage_v(self) -> float:
        """Pack voltage under typical load, V."""
        return self.pack_voltage_at(self.soc)

    @property
    def level(self) -> float:
        """Voltage-gauge battery level in [0, 1] (Table I's "battery level")."""
        return self.level_at(self.soc)

    @property
    def empty(self) -> bool:
        """True at/below cut-off voltage (soc 0): the AGV halts."""
        return self.soc <= 0.0

    @property
    def capacity_as(self) -> float:
        """Capacity the pack holds, in ampere-seconds (coulombs): rated x health."""
        return self.capacity_mah * 3.6 * self.health

    @property
    def charge_rate_per_s(self) -> float:
        """Fraction of the capacity held added per second at the charger (sized for the rated one)."""
        return self.charge_c_rate / 3600.0 / self.health

    def charge(self, duration_s: float) -> float:
        """Charge at the charger rate for ``duration_s`` s; returns the charge added (fraction)."""
        added = self.charged_soc(duration_s) - self.soc
        self.soc += added
        return added

    def charged_soc(self, duration_s: float) -> float:
        """The SoC after ``duration_s`` s more at the charger rate (no side effects)."""
        duration_s = _check_number("duration_s", duration_s)
        if duration_s < 0 or not math.isfinite(duration_s):
            raise ValueError(f"duration_s must be a finite number >= 0, got {duration_s!r}")
        return self.soc + min(1.0 - self.soc, self.charge_rate_per_s * duration_s)

    def __repr__(self) -> str:
        aged = f", health={self.health:.3f}" if self.health != 1.0 else ""
        return f"Battery(soc={self.soc:.4f}, level={self.level:.3f}, voltage_v={self.voltage_v:.3f}{aged})"


Battery._derive_curve()


# ------------------------------------------------------------------ vehicle
class Vehicle:
    """The physical state of one AGV.

    Parameters
    ----------
    battery : Battery
        Its pack (default a full one).
    tyre_wear : float
        Tyre wear b in [0, 1) (0 = new); grows with distance driven.
    driven_s : float
        Driven time since a cold start, s (drivetrain warm-up clock); ``math.inf``
        means fully warmed up.
    odometer_cm : float
        Distance driven, cm.
    """

    __slots__ = ("battery", "tyre_wear", "driven_s", "odometer_cm")

    def __init__(self, battery: Battery | None = None, tyre_wear: float = 0.0,
                 driven_s: float = 0.0, odometer_cm: float = 0.0):
        if battery is None:
            battery = Battery()
        if not isinstance(battery, Battery):
            raise ValueError(f"battery must be a Battery, got {battery!r}")
        tyre_wear = _check_number("tyre_wear", tyre_wear)
        if not 0.0 <= tyre_wear < 1.0:
            raise ValueError(f"tyre_wear must be in [0, 1), got {tyre_wear!r}")
        driven_s = _check_number("driven_s", driven_s)
        if driven_s < 0:
            raise ValueError(f"driven_s must be >= 0, got {driven_s!r}")
        odometer_cm = _check_number("odometer_cm", odometer_cm)
        if odometer_cm < 0:
            raise ValueError(f"odometer_cm must be >= 0, got {odometer_cm!r}")
        self.battery = battery
        self.tyre_wear = tyre_wear
        self.driven_s = driven_s
        self.odometer_cm = odometer_cm

    def __repr__(self) -> str:
        return (f"Vehicle({self.battery!r}, tyre_wear={self.tyre_wear:.4f}, "
                f"driven_s={self.driven_s:.1f}, odometer_cm={self.odometer_cm:.1f})")


# --------------------------------------------------------------- one drive
@dataclass(slots=True)
class ArcDrive:
    """The outcome of one drive on one arc.

    duration_s : elapsed (= observed) time on the arc, s; when halted, the time until the halt.
    completed : False if the battery hit cut-off mid-arc (the AGV halts there).
    fraction : share of the arc's motion done (1.0 when completed).
    soc_start, soc_end : charge SoC before and after. level_start, level_end : gauge levels.
    expected_s : the noise-free expected time C at the start (inf when stalled).
    """

    duration_s: float
    completed: bool
    fraction: float
    soc_start: float
    soc_end: float
    level_start: float
    level_end: float
    expected_s: float


class StandardNormals:
    """Standard normal draws of a numpy Generator, fetched ``block`` at a time.

    ``standard_normal()`` returns the generator's draws in its own order: the same numbers
    as one ``rng.standard_normal()`` per call, as long as nothing else draws from ``rng``
    in between, at a tenth of the cost. ``Physics.drive`` takes one wherever it takes a
    Generator (the simulation's AGVs pass the model's).

    >>> import numpy as np
    >>> draws = StandardNormals(np.random.default_rng(1), block=4)
    >>> reference = np.random.default_rng(1)
    >>> all(draws.standard_normal() == reference.standard_normal() for _ in range(10))
    True
    """

    __slots__ = ("rng", "block", "_stack")

    def __init__(self, rng: np.random.Generator, block: int = 512) -> None:
        if not is_whole(block) or block < 1:
            raise ValueError(f"block={block!r} must be an integer >= 1")
        self.rng = rng
        self.block = block
        self._stack: list[float] = []

    def standard_normal(self) -> float:
        if not self._stack:
            self._stack = self.rng.standard_normal(self.block)[::-1].tolist()
        return self._stack.pop()


# ------------------------------------------------------------------ physics
@dataclass(frozen=True, slots=True)
class PhysicsParams:
    """Drive-model parameters (units in the names; see the module docstring)."""

    overhead_s: float = 0.6358
    v_max_cm_s: float = 28.77
    k_v_cm_s_per_v: float = 16.61
    v_drop_v: float = 2.0
    r_motor_ohm: float = 3.0
    i_roll_a: float = 0.6
    i_idle_a: float = 0.35
    wear_gain: float = 0.3
    load_gain: float = 0.2
    warmup_gain: float = 2.0
    warmup_tau_s: float = 300.0
    noise_sigma: float = 0.03
    wear_per_cm: float = 5e-9

    def __post_init__(self) -> None:
        for f in fields(self):
            value = _check_number(f.name, getattr(self, f.name))
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{f.name} must be a finite number >= 0, got {value!r}")
        for name in ("v_max_cm_s", "k_v_cm_s_per_v", "r_motor_ohm", "warmup_tau_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")


_PAPER_PARAMS = PhysicsParams()


def _check_arc(length_cm: float, surface: float, load: float, obstacle_s: float) -> None:
    # Fast path first: plain floats in range pass with four comparisons.
    if not (type(length_cm) is float and 0.0 <= length_cm < math.inf):
        length_cm = _check_number("length_cm", length_cm)
        if not (0.0 <= length_cm < math.inf):
            raise ValueError(f"length_cm must be a finite number >= 0, got {length_cm!r}")
    if not (type(surface) is float and 0.0 < surface < math.inf):
        surface = _check_number("surface", surface)
        if not (0.0 < surface < math.inf):
            raise ValueError(f"surface must be a finite friction factor > 0, got {surface!r}")
    if not (type(load) is float and 0.0 <= load <= 1.0):
        load = _check_number("load", load)
        if not 0.0 <= load <= 1.0:
            raise ValueError(f"load must be a payload fraction in [0, 1], got {load!r}")
    if not (type(obstacle_s) is float and 0.0 <= obstacle_s < math.inf):
        obstacle_s = _check_number("obstacle_s", obstacle_s)
        if not (0.0 <= obstacle_s < math.inf):
            raise ValueError(f"obstacle_s must be a finite number of s >= 0, got {obstacle_s!r}")


class Physics:
    """The ground truth C(t, e, b, f, o) of an AGV on an arc.

    Parameters
    ----------
    params : PhysicsParams, optional
        Drive-model parameters; the default is the Table I calibration.
    """

    def __init__(self, params: PhysicsParams | None = None):
        if params is None:
            params = PhysicsParams()
        if not isinstance(params, PhysicsParams):
            raise ValueError(f"params must be a PhysicsParams, got {params!r}")
        self.params = params
        # an aged pack's sag is the paper pack's at the same share of the nominal draw: every
        # type's pack is the paper's curve, scaled (its motor resistance is scaled the same way)
        paper = _PAPER_PARAMS
        self._sag_per_a = (paper.i_idle_a + paper.i_roll_a) / (params.i_idle_a + params.i_roll_a)

    def __repr__(self) -> str:
        return f"Physics({self.params!r})"

    # -- the model, shared by every public method
    def _motion(self, veh: Vehicle, voltage_v: float, length_cm: float, surface: float,
                load: float) -> tuple[float, float, float]:
        """(noise-free motion time s or inf, cruise speed cm/s, battery current while moving A)."""
        p = self.params
        i_m = p.i_roll_a * surface * (1.0 + p.wear_gain * veh.tyre_wear) * (1.0 + p.load_gain * load)
        w = p.warmup_gain * math.exp(-veh.driven_s / p.warmup_tau_s)
        # an aged pack sags by its extra resistance x the current (the cold drag's left out: small)
        sag = veh.battery.extra_resistance_ohm * (p.i_idle_a + i_m) * self._sag_per_a
        v = p.k_v_cm_s_per_v * (voltage_v - sag - p.v_drop_v - p.r_motor_ohm * i_m) / (1.0 + w)
        if v > p.v_max_cm_s:
            v = p.v_max_cm_s
        if v <= 0.0 or veh.battery.soc <= 0.0:
            return math.inf, v, p.i_idle_a + i_m
        # the cold drag torque is proportional to speed: its current is w v / (k_v R)
        current = p.i_idle_a + i_m + w * v / (p.k_v_cm_s_per_v * p.r_motor_ohm)
        return p.overhead_s + length_cm / v, v, current

    def speed_cm_s(self, veh: Vehicle, surface: float, load: float = 0.0) -> float:
        """Cruise speed now, cm/s (<= 0 means the motors stall)."""
        _check_arc(0.0, surface, load, 0.0)
        return self._motion(veh, veh.battery.voltage_v, 0.0, surface, load)[1]

    # -- public API
    def expected_traversal_s(self, veh: Vehicle, length_cm: float, surface: float,
                             load: float = 0.0, obstacle_s: float = 0.0) -> float:
        """The true expected traversal time C of one arc for ``veh`` now, s (no side effects,
        no noise; ``inf`` when the motors stall or the battery is empty)."""
        _check_arc(length_cm, surface, load, obstacle_s)
        return self._motion(veh, veh.battery.voltage_v, length_cm, surface, load)[0] + obstacle_s

    def push_stalled(self, veh: Vehicle, surface: float, seconds: float, load: float = 0.0) -> float:
        """``veh`` pushes against a floor its motors cannot move it over for ``seconds`` (until its
        stall detection stops it): drains the stall current; returns its SoC after."""
        _check_arc(0.0, surface, load, 0.0)
        bat = veh.battery
        bat.soc = max(0.0, bat.soc - self._motion(veh, bat.voltage_v, 0.0, surface, load)[2] * seconds / bat.capacity_as)
        return bat.soc

    def energy_fraction(self, veh: Vehicle, length_cm: float, surface: float, load: float = 0.0) -> float:
        """Expected charge fraction one traversal draws (``inf`` when stalled)."""
        _check_arc(length_cm, surface, load, 0.0)
        t, _v, current = self._motion(veh, veh.battery.voltage_v, length_cm, surface, load)
        return current * t / veh.battery.capacity_as

    def drive(self, veh: Vehicle, length_cm: float, surface: float, rng: np.random.Generator | StandardNormals,
              load: float = 0.0, obstacle_s: float = 0.0, stop_stalled: bool = False) -> ArcDrive | None:
        """Drive ``veh`` over one arc: drains its battery, advances its warm-up and tyre wear.

        The observed time carries multiplicative lognormal noise drawn from ``rng``
        (one standard normal per call, also when the AGV halts; a Generator or its
        :class:`StandardNormals`). ``stop_stalled``: when its motors cannot move it over the floor
        now (cruise speed <= 0, its battery not empty), None, with nothing drawn or driven (its
        stall detection stops it: :meth:`push_stalled`); else it pushes in place until cut-off.
        """
        _check_arc(length_cm, surface, load, obstacle_s)
        p = self.params
        bat = veh.battery
        soc0 = bat.soc
        voltage0 = bat.voltage_v
        expected, speed, current = self._motion(veh, voltage0, length_cm, surface, load)
        if stop_stalled and speed <= 0.0 and soc0 > 0.0:
            return None
        sigma = p.noise_sigma
        noise = math.exp(sigma * rng.standard_normal() - 0.5 * sigma * sigma)
        motion = expected * noise
        capacity = bat.capacity_as
        avail = soc0 * capacity  # A s left before cut-off
        wait_charge = p.i_idle_a * obstacle_s
        completed = True
        fraction = 1.0
        if avail <= 0.0:
            duration, motion_done, fraction, completed, used = 0.0, 0.0, 0.0, False, 0.0
        elif wait_charge >= avail:
            # halts while waiting for the obstacle to clear
            duration = avail / p.i_idle_a
            motion_done, fraction, completed, used = 0.0, 0.0, False, avail
        else:
            need = current * motion
            if need < avail - wait_charge:
                motion_done, used = motion, wait_charge + need
            else:
                motion_done = (avail - wait_charge) / current
                fraction = 0.0 if motion == math.inf else motion_done / motion
                completed, used = False, avail
            duration = obstacle_s + motion_done
        if completed:
            bat.soc = soc0 - used / capacity
            if bat.soc < 0.0:
                bat.soc = 0.0
        else:
            bat.soc = 0.0
        veh.driven_s += motion_done
        driven_cm = length_cm * fraction
        veh.odometer_cm += driven_cm
        veh.tyre_wear += p.wear_per_cm * driven_cm * surface * (1.0 - veh.tyre_wear)
        level0 = (voltage0 - bat._CUTOFF_PACK_V) / bat._GAUGE_SPAN_V
        return ArcDrive(duration, completed, fraction, soc0, bat.soc, level0, bat.level,
                        expected + obstacle_s)


DEFAULT_PHYSICS = Physics()


if __name__ == "__main__":  # the README's ``python -m agvfleet.physics``: Table I beside the simulation
    from agvfleet.paper import main

    main()
