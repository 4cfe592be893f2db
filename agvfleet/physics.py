"""Ground-truth physics of one AGV on one arc: the cost parameter C(t, e, b, f, o).

This module is the only place that knows the true traversal time of an arc. It
models a small differential-drive AGV powered by a pack of four AA NiMH cells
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

Calibration to Table I (``fit_table1``)
--------------------------------------
Fixed physical choices: v_drop = 2.0 V (L298-type bridge), R_motor = 3.0 ohm (two
motors in parallel), i_roll = 0.6 A on the reference floor, i_idle = 0.35 A, the
battery curve above. Fitted by ``scipy.optimize.least_squares`` (``fit_table1()``,
from a generic start) on the relative error of the noise-free expected time of a
warmed-up vehicle (new tyres, no load) at full charge (Table I's "realistic static
cost") and at gauge levels 0.9 ... 0.5, on arcs 516 (30 cm, region rough), 245
(17 cm, worn) and 912 (45 cm, smooth) -- six parameters, 18 cells::

    overhead_s = 0.6358 s, v_max_cm_s = 28.77 cm/s, k_v_cm_s_per_v = 16.61 cm/s/V,
    surfaces  rough = 1.073, worn = 1.175, smooth = 0.951   (plain = 1.0)

(the surfaces are ``agvfleet.floor.PAPER_MAP_SURFACES``). Mean absolute relative
error 3.9 %, worst cell 8.4 % (516 at 90 %), by simulation (``table1_comparison``,
n = 200, seed 0). The residual is structural: t = a + L / v with v linear in the
voltage is convex in the gauge level, while the paper's columns are nearly linear
and rounded to 0.1 s. On the smooth arc 912 the speed loop holds the cap at full
charge and still at 90 %, which is why its static and 90 % columns coincide; 516
runs just below the cap at full charge. On the worn arc 245 the motors stall at
gauge level 0.07, just before cut-off (in the knee, soc ~0.003). ``fit_table1()``
reproduces the defaults above to within 0.1 % (tested).
Not in Table I (which is characterised warmed up and averaged) and set by hand so
that one drain of arc 516 shows Experiment I's three phases: warmup_gain = 2.0,
warmup_tau_s = 300 s (an early fall from ~3.9 s to ~2.6 s over the first ~300
traversals), the plateau slope (a long flat span, 2.55 to 2.75 s over soc 0.85 ->
0.15) and the knee (a sharp rise to > 7 s before the halt); noise_sigma = 0.03,
wear_gain = 0.3, load_gain = 0.2, wear_per_cm = 5e-9.

The Euclidean heuristic the paper compares against is not physics: it is
``agvfleet.floor.heuristic_time_s`` = NOMINAL_OVERHEAD_S + length / NOMINAL_SPEED_CM_S
with NOMINAL_SPEED_CM_S = 35 cm/s and NOMINAL_OVERHEAD_S = 0.69 s (a least-squares
fit of the paper's Euclidean column), reported beside the simulation by
:func:`table1_comparison`. ``python -m agvfleet.physics`` prints the comparison.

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
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from agvfleet.domain import DEFAULT_PAYLOAD  # one definition, shared with the controller

#: A charger (L0) stops charging at this SoC; the AGV then goes back to work.
CHARGE_TO = 0.95

__all__ = [
    "Battery", "Vehicle", "PhysicsParams", "Physics", "ArcDrive", "StandardNormals", "DEFAULT_PHYSICS",
    "fit_table1", "table1_comparison", "TABLE1_LEVELS", "PAPER_TABLE1", "CHARGE_TO", "DEFAULT_PAYLOAD",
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
        Charger current as a multiple of the capacity per hour (default 0.5 C).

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

    __slots__ = ("soc", "capacity_mah", "charge_c_rate")

    def __init__(self, soc: float = 1.0, capacity_mah: float = 1900.0, charge_c_rate: float = 0.5):
        soc = _check_number("soc", soc)
        if not 0.0 <= soc <= 1.0:
            raise ValueError(f"soc must be in [0, 1], got {soc!r}")
        capacity_mah = _check_number("capacity_mah", capacity_mah)
        if not (capacity_mah > 0 and math.isfinite(capacity_mah)):
            raise ValueError(f"capacity_mah must be a positive finite number, got {capacity_mah!r}")
        charge_c_rate = _check_number("charge_c_rate", charge_c_rate)
        if not (charge_c_rate > 0 and math.isfinite(charge_c_rate)):
            raise ValueError(f"charge_c_rate must be a positive finite number, got {charge_c_rate!r}")
        self.soc = soc
        self.capacity_mah = capacity_mah
        self.charge_c_rate = charge_c_rate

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
        """Capacity in ampere-seconds (coulombs)."""
        return self.capacity_mah * 3.6

    @property
    def charge_rate_per_s(self) -> float:
        """Fraction of capacity added per second at the charger."""
        return self.charge_c_rate / 3600.0

    def charge(self, duration_s: float) -> float:
        """Charge at the charger rate for ``duration_s`` s; returns the charge added (fraction)."""
        duration_s = _check_number("duration_s", duration_s)
        if duration_s < 0 or not math.isfinite(duration_s):
            raise ValueError(f"duration_s must be a finite number >= 0, got {duration_s!r}")
        added = min(1.0 - self.soc, self.charge_rate_per_s * duration_s)
        self.soc += added
        return added

    def __repr__(self) -> str:
        return f"Battery(soc={self.soc:.4f}, level={self.level:.3f}, voltage_v={self.voltage_v:.3f})"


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
        if isinstance(block, bool) or not isinstance(block, int) or block < 1:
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

    def __repr__(self) -> str:
        return f"Physics({self.params!r})"

    # -- the model, shared by every public method
    def _motion(self, veh: Vehicle, voltage_v: float, length_cm: float, surface: float,
                load: float) -> tuple[float, float, float]:
        """(noise-free motion time s or inf, cruise speed cm/s, battery current while moving A)."""
        p = self.params
        i_m = p.i_roll_a * surface * (1.0 + p.wear_gain * veh.tyre_wear) * (1.0 + p.load_gain * load)
        w = p.warmup_gain * math.exp(-veh.driven_s / p.warmup_tau_s)
        v = p.k_v_cm_s_per_v * (voltage_v - p.v_drop_v - p.r_motor_ohm * i_m) / (1.0 + w)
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

    def energy_fraction(self, veh: Vehicle, length_cm: float, surface: float, load: float = 0.0) -> float:
        """Expected charge fraction one traversal draws (``inf`` when stalled)."""
        _check_arc(length_cm, surface, load, 0.0)
        t, _v, current = self._motion(veh, veh.battery.voltage_v, length_cm, surface, load)
        return current * t / veh.battery.capacity_as

    def drive(self, veh: Vehicle, length_cm: float, surface: float, rng: np.random.Generator | StandardNormals,
              load: float = 0.0, obstacle_s: float = 0.0) -> ArcDrive:
        """Drive ``veh`` over one arc: drains its battery, advances its warm-up and tyre wear.

        The observed time carries multiplicative lognormal noise drawn from ``rng``
        (one standard normal per call, also when the AGV halts; a Generator or its
        :class:`StandardNormals`).
        """
        _check_arc(length_cm, surface, load, obstacle_s)
        p = self.params
        bat = veh.battery
        soc0 = bat.soc
        voltage0 = bat.voltage_v
        sigma = p.noise_sigma
        noise = math.exp(sigma * rng.standard_normal() - 0.5 * sigma * sigma)
        expected, _v, current = self._motion(veh, voltage0, length_cm, surface, load)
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


def reference_drives_s(physics: Physics, lengths_cm: np.ndarray, surfaces: np.ndarray,
                       rng: np.random.Generator, repeats: int = 3) -> np.ndarray:
    """Mean observed time of ``repeats`` drives of each arc by the commissioning AGV, s.

    The reference AGV is warmed up, empty, starts with new tyres and a full battery before
    every drive; it drives arc 0 ``repeats`` times, then arc 1, ... with one standard normal
    per drive from ``rng``, and its tyres wear on the way. The numbers are exactly those of
    that loop of :meth:`Physics.drive` (the same draws, the same floating-point operations
    in the same order), computed in bulk; a loop runs instead when a drive would not end
    normally (motors stalled, battery empty mid-arc) or ``physics`` is a subclass.

    >>> import numpy as np
    >>> t = reference_drives_s(DEFAULT_PHYSICS, np.array([30.0, 45.0]), np.array([1.073, 0.951]),
    ...                        np.random.default_rng(0))
    >>> [round(float(x), 3) for x in t]
    [1.742, 2.198]
    """
    lengths = np.repeat(np.asarray(lengths_cm, dtype=float), repeats)
    surface = np.repeat(np.asarray(surfaces, dtype=float), repeats)
    plain = (type(physics) is Physics and len(lengths) > 0 and (lengths >= 0).all() and (surface > 0).all()
             and np.isfinite(lengths).all() and np.isfinite(surface).all())
    z = rng.standard_normal(len(lengths))
    fast = _reference_bulk(physics.params, lengths, surface, z) if plain else None
    if fast is None:
        fast = _reference_loop(physics, lengths, surface, z)
    total = fast.reshape(-1, repeats)
    out = total[:, 0].copy()
    for r in range(1, repeats):
        out = out + total[:, r]
    return out / repeats


class _Draws:
    """A Generator stand-in handing out pre-drawn standard normals in order."""

    def __init__(self, draws: np.ndarray):
        self._draws = iter(draws.tolist())

    def standard_normal(self) -> float:
        return next(self._draws)


def _reference_loop(physics: Physics, lengths: np.ndarray, surface: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The reference drives one by one (one reference vehicle: its tyres wear on the way)."""
    reference = Vehicle(battery=Battery(soc=1.0), tyre_wear=0.0, driven_s=math.inf)
    draws = _Draws(z)
    out = []
    for length_cm, f in zip(lengths.tolist(), surface.tolist()):
        reference.battery = Battery(soc=1.0)
        out.append(physics.drive(reference, length_cm, f, draws).duration_s)
    return np.array(out, dtype=float)


def _reference_bulk(p: PhysicsParams, lengths: np.ndarray, surface: np.ndarray, z: np.ndarray) -> np.ndarray | None:
    """Every reference drive's duration in bulk (``Physics.drive``'s operations, elementwise),
    or None when one would stall or halt (then the loop gives the exact numbers)."""
    # tyre wear before each drive: b += wear_per_cm * length * surface * (1 - b), in order
    grow = (p.wear_per_cm * lengths * surface).tolist()
    wear = [0.0] * len(grow)
    b = 0.0
    for k, c in enumerate(grow):
        wear[k] = b
        b += c * (1.0 - b)
    voltage = Battery.pack_voltage_at(1.0)
    w = p.warmup_gain * math.exp(-math.inf / p.warmup_tau_s)
    i_m = p.i_roll_a * surface * (1.0 + p.wear_gain * np.array(wear)) * (1.0 + p.load_gain * 0.0)
    v = p.k_v_cm_s_per_v * (voltage - p.v_drop_v - p.r_motor_ohm * i_m) / (1.0 + w)
    v = np.minimum(v, p.v_max_cm_s)
    if not (v > 0.0).all():
        return None
    current = p.i_idle_a + i_m + w * v / (p.k_v_cm_s_per_v * p.r_motor_ohm)
    expected = p.overhead_s + lengths / v
    sigma = p.noise_sigma
    exponent = (sigma * z - 0.5 * sigma * sigma).tolist()
    motion = expected * np.array([math.exp(x) for x in exponent])
    capacity = Battery(soc=1.0).capacity_as
    if not (current * motion < 1.0 * capacity - p.i_idle_a * 0.0).all():
        return None  # a drive would empty the battery mid-arc
    return 0.0 + motion


# ------------------------------------------------------------- calibration
#: Table I's columns and the gauge level each stands for.
TABLE1_LEVELS = {"static_s": 1.0, "soc_90_s": 0.9, "soc_80_s": 0.8, "soc_70_s": 0.7,
                 "soc_60_s": 0.6, "soc_50_s": 0.5}
#: The paper-map arc, its region.
TABLE1_ARCS = {"516": "rough", "245": "worn", "912": "smooth"}


#: The paper's Table I (seconds), as in data/paper_table1.csv of the shared data.
PAPER_TABLE1 = {
    "516": {"euclidean_cm": 30, "euclidean_s": 1.5, "static_s": 1.7, "soc_90_s": 1.7, "soc_80_s": 1.9,
            "soc_70_s": 2.3, "soc_60_s": 2.5, "soc_50_s": 2.8},
    "245": {"euclidean_cm": 17, "euclidean_s": 1.2, "static_s": 1.3, "soc_90_s": 1.5, "soc_80_s": 1.5,
            "soc_70_s": 1.8, "soc_60_s": 1.97, "soc_50_s": 2.0},
    "912": {"euclidean_cm": 45, "euclidean_s": 2.0, "static_s": 2.2, "soc_90_s": 2.2, "soc_80_s": 2.4,
            "soc_70_s": 2.7, "soc_60_s": 2.9, "soc_50_s": 3.0},
}


def _table1_arcs() -> dict[str, tuple[float, str]]:
    from agvfleet.floor import ShopFloor

    floor = ShopFloor.builtin("paper-map")
    out = {}
    for name in TABLE1_ARCS:
        u, v = floor.named_arc(name)
        out[name] = (floor.arc_length_cm(u, v), floor.graph.edges[u, v]["region"])
    return out


def fit_table1(table: dict[str, dict[str, float]] | None = None,
               base: PhysicsParams | None = None) -> dict[str, Any]:
    """Least-squares fit of the drive model to Table I (see the module docstring).

    Fits overhead_s, v_max_cm_s, k_v_cm_s_per_v and the rough/worn/smooth surfaces
    on the relative error of the noise-free expected time of a warmed-up vehicle at
    each column's gauge level; other parameters stay at their defaults. Returns a
    dict with ``params`` (a PhysicsParams), ``surfaces`` (region -> factor),
    ``expected_s`` (arc -> column -> s), ``mare`` and ``max_rel_error``.
    Starts from a generic guess, so it reproduces the defaults independently.
    ``table`` maps arc name -> column -> paper seconds (default :data:`PAPER_TABLE1`);
    ``base`` holds the parameters not fitted (default ``PhysicsParams()``).

    >>> fit = fit_table1()
    >>> round(fit["surfaces"]["rough"], 3), round(fit["mare"], 3)
    (1.073, 0.039)
    """
    from scipy.optimize import least_squares

    rows = PAPER_TABLE1 if table is None else table
    base = PhysicsParams() if base is None else base
    if not isinstance(base, PhysicsParams):
        raise ValueError(f"base must be a PhysicsParams, got {base!r}")
    arcs = _table1_arcs()
    cells = [(name, col, TABLE1_LEVELS[col], float(rows[name][col]))
             for name in TABLE1_ARCS for col in TABLE1_LEVELS]
    socs = {lvl: Battery.soc_at_level(lvl) for lvl in TABLE1_LEVELS.values()}
    regions = ("rough", "worn", "smooth")

    def model(x: np.ndarray) -> tuple[Physics, dict[str, float]]:
        params = replace(base, overhead_s=float(x[0]), v_max_cm_s=float(x[1]),
                         k_v_cm_s_per_v=float(x[2]))
        return Physics(params), {r: float(f) for r, f in zip(regions, x[3:])}

    def predict(x: np.ndarray) -> list[float]:
        phys, surf = model(x)
        out = []
        for name, _col, lvl, _paper in cells:
            length, region = arcs[name]
            veh = Vehicle(Battery(socs[lvl]), driven_s=math.inf)
            out.append(phys.expected_traversal_s(veh, length, surf[region]))
        return out

    paper = np.array([c[3] for c in cells])

    def residuals(x: np.ndarray) -> np.ndarray:
        t = np.array(predict(x))
        t[~np.isfinite(t)] = 1e3
        return (t - paper) / paper

    # Where the top speed is not the limit (v_max far above the drive speeds) the cost is flat in
    # v_max, and a loose stop or a one-sided Jacobian can end there (scipy 1.18 did, at v_max 180
    # cm/s, cost 5 % above the optimum): central differences, tight tolerances, and the best of
    # two starts make the fit the same on every scipy this package accepts.
    bounds = ([0.0, 5.0, 1.0, 0.1, 0.1, 0.1], [3.0, 200.0, 200.0, 3.0, 3.0, 3.0])
    starts = (np.array([0.7, 30.0, 15.0, 1.0, 1.0, 1.0]), np.array([0.5, 60.0, 20.0, 1.0, 1.0, 1.0]))
    fits = [least_squares(residuals, x0, bounds=bounds, x_scale=[0.1, 1.0, 1.0, 0.05, 0.05, 0.05], jac="3-point",
                          ftol=1e-12, xtol=1e-12, gtol=1e-12) for x0 in starts]
    fit = min(fits, key=lambda f: f.cost)
    phys, surf = model(fit.x)
    pred = predict(fit.x)
    rel = (np.array(pred) - paper) / paper
    expected: dict[str, dict[str, float]] = {}
    for (name, col, _l, _p), t in zip(cells, pred):
        expected.setdefault(name, {})[col] = t
    return {"params": phys.params, "surfaces": {k: float(v) for k, v in surf.items()},
            "expected_s": expected, "mare": float(np.abs(rel).mean()),
            "max_rel_error": float(np.abs(rel).max()), "optimizer": fit}


def table1_comparison(physics: Physics | None = None, n: int = 200, seed: int = 0):
    """Simulate the 18 cells of Table I and compare with the paper.

    For every arc (516, 245, 912 of the paper-map floor) and column, ``n`` drives
    of a warmed-up vehicle with new tyres whose battery gauge reads the column's
    level (full charge for ``static_s``), each from the same state, with one seeded
    rng; ``simulated_s`` is their mean. ``rel_error`` = simulated / paper - 1.
    ``heuristic_s`` is the Euclidean heuristic (floor.heuristic_time_s).

    >>> df = table1_comparison(n=20)
    >>> len(df), bool((df.rel_error.abs() < 0.10).all())
    (18, True)
    """
    import pandas as pd

    from agvfleet.floor import ShopFloor, heuristic_time_s

    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    phys = DEFAULT_PHYSICS if physics is None else physics
    if not isinstance(phys, Physics):
        raise ValueError(f"physics must be a Physics, got {physics!r}")
    rng = np.random.default_rng(seed)
    rows = PAPER_TABLE1
    floor = ShopFloor.builtin("paper-map")
    out = []
    for name in TABLE1_ARCS:
        u, v = floor.named_arc(name)
        length, surface = floor.arc_length_cm(u, v), floor.arc_surface(u, v)
        for col, level in TABLE1_LEVELS.items():
            soc = 1.0 if level == 1.0 else Battery.soc_at_level(level)
            total = 0.0
            for _ in range(n):
                veh = Vehicle(Battery(soc), driven_s=math.inf)
                total += phys.drive(veh, length, surface, rng).duration_s
            simulated = total / n
            paper = float(rows[name][col])
            out.append({"arc": name, "column": col, "paper_s": paper, "simulated_s": simulated,
                        "rel_error": simulated / paper - 1.0, "level": level, "soc": soc,
                        "length_cm": length, "surface": surface,
                        "heuristic_s": heuristic_time_s(length),
                        "paper_euclidean_s": float(rows[name]["euclidean_s"])})
    return pd.DataFrame(out)


def main() -> None:
    import pandas as pd

    df = table1_comparison()
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(df[["arc", "column", "level", "soc", "paper_s", "simulated_s", "rel_error",
                  "heuristic_s", "paper_euclidean_s"]].round(4).to_string(index=False))
    print(f"mean absolute relative error: {df.rel_error.abs().mean():.4f}  "
          f"(worst {df.rel_error.abs().max():.4f})")


if __name__ == "__main__":
    main()
