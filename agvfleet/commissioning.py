"""The one-time characterisation of a floor: a reference AGV's measured time of every arc.

What the paper calls the realistic static cost: at commissioning, a warmed-up reference AGV
(empty, new tyres) drives each arc a few times on a full battery, and the mean of the
measured (noisy) durations is the arc's static cost -- the base of the ``static`` and
``estimated`` policies. The drives are computed in bulk, elementwise, with exactly the
numbers (the same draws, the same floating-point operations in the same order) of one
:meth:`agvfleet.physics.Physics.drive` after another.

>>> import numpy as np
>>> from agvfleet.floor import ShopFloor
>>> from agvfleet.physics import DEFAULT_PHYSICS
>>> costs = characterise(ShopFloor.builtin("paper-fig"), DEFAULT_PHYSICS, np.random.default_rng(0))
>>> all(t > 0 for t in costs.values())
True
"""

from __future__ import annotations

import math

import numpy as np

from agvfleet.bulk import arcs_of
from agvfleet.floor import ShopFloor
from agvfleet.physics import Battery, Physics, PhysicsParams, Vehicle

__all__ = ["characterise", "reference_drives_s"]


def characterise(floor: ShopFloor, physics: Physics, rng: np.random.Generator,
                 repeats: int = 3) -> dict[tuple[str, str], float]:
    """One-time characterisation at full battery: the measured time of every arc.

    A warmed-up reference AGV (no tyre wear, empty) drives each arc ``repeats``
    times on a full battery; the mean of the *measured* (noisy) durations is the
    arc's static cost -- what the paper calls the realistic static cost. The drives are
    computed in bulk (:func:`reference_drives_s`), the same numbers as one
    :meth:`Physics.drive` after another.
    """
    arcs = arcs_of(floor.graph)
    lengths = np.array([d["length"] for _, _, d in arcs], dtype=float)
    surfaces = np.array([d["surface"] for _, _, d in arcs], dtype=float)
    means = reference_drives_s(physics, lengths, surfaces, rng, repeats).tolist()
    return {(u, v): t for (u, v, _), t in zip(arcs, means)}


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
    >>> from agvfleet.physics import DEFAULT_PHYSICS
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
