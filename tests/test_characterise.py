"""The commissioning run in bulk gives exactly the numbers of the drive-by-drive loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agvfleet.floor import ShopFloor
from agvfleet.commissioning import characterise
from agvfleet.physics import Battery, Physics, PhysicsParams, Vehicle


def loop_characterise(floor, physics, rng, repeats=3):
    """The characterisation as it was written first: one Physics.drive after another."""
    reference = Vehicle(battery=Battery(soc=1.0), tyre_wear=0.0, driven_s=math.inf)
    costs = {}
    for u, v, d in floor.graph.edges(data=True):
        total = 0.0
        for _ in range(repeats):
            reference.battery = Battery(soc=1.0)
            total += physics.drive(reference, d["length"], d["surface"], rng).duration_s
        costs[u, v] = total / repeats
    return costs


def odd_floor(surface: float, length: float) -> ShopFloor:
    return ShopFloor.from_spec({"nodes": [{"id": "A", "x": 0, "y": 0, "kind": "port"},
                                          {"id": "B", "x": 30, "y": 0, "kind": "port"},
                                          {"id": "C", "x": 60, "y": 0, "kind": "junction"}],
                                "arcs": [{"from": "A", "to": "B"},
                                         {"from": "B", "to": "C", "surface": surface, "length": length}]})


class SlowPhysics(Physics):
    def drive(self, veh, length_cm, surface, rng, load=0.0, obstacle_s=0.0):
        out = super().drive(veh, length_cm, surface, rng, load, obstacle_s)
        out.duration_s *= 2.0
        return out


@pytest.mark.parametrize("floor,physics", [
    (ShopFloor.builtin("paper-map"), Physics()),
    (ShopFloor.builtin("grid:30x30"), Physics()),  # long enough for the tyres to wear measurably
    (odd_floor(3.0, 30.0), Physics()),  # the motors stall on B-C: the loop runs
    (odd_floor(1.0, 5e6), Physics()),  # the battery empties on B-C: the loop runs
    (ShopFloor.builtin("paper-fig"), Physics(PhysicsParams(wear_per_cm=1e-4, warmup_gain=0.5))),
    (ShopFloor.builtin("paper-fig"), SlowPhysics()),
])
def test_bulk_characterisation_is_bit_identical_to_the_loop(floor, physics):
    bulk = characterise(floor, physics, np.random.default_rng(11))
    loop = loop_characterise(floor, physics, np.random.default_rng(11))
    assert list(bulk) == list(loop)
    assert all(bulk[a] == loop[a] for a in loop), "every static cost to the last bit"
    # the generator is left where the loop leaves it
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    characterise(floor, physics, r1)
    loop_characterise(floor, physics, r2)
    assert r1.random() == r2.random()
