"""Vehicle types: datasheets in a scenario, physics scaled by them, validation (issue 13)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from agvfleet.model import FleetModel
from agvfleet.physics import Battery, Physics, PhysicsParams, Vehicle
from agvfleet.scenario import ScenarioError, load_builtin, parse_scenario
from agvfleet.vehicles import BUILTIN_TYPES, PAPER_ROBOT

BASE = {"name": "vt", "floor": {"layout": "paper-map"},
        "tasks": [{"id": "T1", "pickup": "P5", "dropoff": "P16"}]}


def scenario(vehicles=None, fleet=None):
    data = dict(BASE, fleet=fleet or [{"id": "A1", "at": "J1", "type": "big"}])
    if vehicles is not None:
        data["vehicles"] = vehicles
    return parse_scenario(data, "vt.yaml")


def test_the_paper_robot_is_the_table1_calibration():
    p = PhysicsParams()
    assert PAPER_ROBOT.physics_params() is not None and PAPER_ROBOT.physics_params() == p
    assert (PAPER_ROBOT.max_speed_cm_s, PAPER_ROBOT.idle_current_a) == (p.v_max_cm_s, p.i_idle_a)
    assert PAPER_ROBOT.drive_current_a == pytest.approx(p.i_idle_a + p.i_roll_a)
    assert PAPER_ROBOT.battery(0.5).capacity_mah == Battery().capacity_mah
    base = Physics()
    assert PAPER_ROBOT.physics(base) is base


def test_a_type_scales_speed_and_current():
    w = BUILTIN_TYPES["warehouse"]
    phys, paper = w.physics(), Physics()
    veh = Vehicle(w.battery(0.5), driven_s=math.inf)
    ref = Vehicle(Battery(0.5), driven_s=math.inf)
    v_ratio = phys.speed_cm_s(veh, 1.0) / paper.speed_cm_s(ref, 1.0)
    assert v_ratio == pytest.approx(150.0 / 28.77, rel=1e-9)
    # cruising current on the reference floor is the datasheet's (warm, new tyres, empty)
    t = phys.expected_traversal_s(veh, 1000.0, 1.0)
    e = phys.energy_fraction(veh, 1000.0, 1.0)
    assert e * veh.battery.capacity_as / t == pytest.approx(w.drive_current_a, rel=1e-9)
    d = phys.drive(veh, 1000.0, 1.0, np.random.default_rng(0))
    assert d.completed and d.soc_end < d.soc_start


def test_agvs_of_a_type_drive_by_its_physics(tmp_path):
    s = scenario({"big": {"battery_mah": 40000, "nominal_v": 24, "max_speed_cm_s": 120}},
                 [{"id": "A1", "at": "J1", "type": "big"}, {"id": "A2", "at": "J2"},
                  {"id": "A3", "at": "J3", "type": "warehouse"}])
    model = FleetModel(s, seed=1)
    assert model.agvs["A1"].vehicle.battery.capacity_mah == 40000
    assert model.agvs["A1"].physics.params.v_max_cm_s == 120
    assert model.agvs["A2"].physics is model.physics
    assert model.agvs["A3"].vehicle_type.name == "warehouse"
    again = parse_scenario(s.to_dict(), "again.yaml")
    assert again.vehicle_types == s.vehicle_types and again.fleet_spec == s.fleet_spec


def test_builtin_scenarios_have_paper_robots_only():
    s = load_builtin("paper-map")
    assert s.reference_type == "paper" and not s.vehicle_types


@pytest.mark.parametrize("entry, field, words", [
    ({"battery_mah": -5}, "vehicles.big.battery_mah", "greater than 0"),
    ({"battery_mah": 0}, "vehicles.big.battery_mah", "greater than 0"),
    ({"max_speed_cm_s": 400}, "vehicles.big.max_speed_cm_s", "beyond the motor model"),
    ({"colour": "red"}, "vehicles.big.colour", "unknown field"),
    ({"nominal_v": 12, "cells": 4}, "vehicles.big.nominal_v", "does not match 4 NiMH cells"),
    ({"idle_current_a": 2.0, "drive_current_a": 1.0}, "vehicles.big.drive_current_a", "must exceed"),
    ({"payload_kg": -1}, "vehicles.big.payload_kg", "greater than or equal to 0"),
])
def test_bad_vehicle_types_name_the_field(entry, field, words):
    with pytest.raises(ScenarioError) as err:
        scenario({"big": entry})
    assert err.value.field == field and words in err.value.message


def test_unknown_type_in_the_fleet():
    with pytest.raises(ScenarioError) as err:
        scenario({}, [{"id": "A1", "at": "J1", "type": "bigg"}])
    assert err.value.field == "fleet[0].type" and "unknown vehicle type 'bigg'" in err.value.message
    with pytest.raises(ScenarioError) as err:
        parse_scenario(dict(BASE, fleet={"count": 2, "type": "nope"}), "g.yaml")
    assert err.value.field == "fleet.type"


def test_bad_type_exits_2_with_one_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: b\nfloor: {layout: paper-map}\nvehicles:\n  big: {battery_mah: -1}\n"
                    "fleet: [{id: A1, at: J1, type: big}]\n")
    out = subprocess.run([sys.executable, "-m", "agvfleet.cli", "run", str(path), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "vehicles.big.battery_mah" in out.stderr
    assert "Traceback" not in out.stderr
