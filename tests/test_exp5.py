"""Experiment V at a tiny size: both parts, their files, columns and the summary."""

from __future__ import annotations

import pandas as pd

from experiments import exp5_traffic as exp5


def test_exp5_tiny(tmp_path):
    files = exp5.run(tmp_path, sizes=(10,), until_s=60.0, replications=1, floors_plan=(1, 900.0),
                      admission_plan=(1, 600.0), workers=0)
    assert {p.name for p in files} == set(exp5.FILES)
    for name in exp5.FILES:
        assert (tmp_path / name).stat().st_size > 0
    runs = pd.read_csv(tmp_path / "exp5_traffic.csv")
    assert len(runs) == len(exp5.RULES) * len(exp5.POLICIES)
    assert set(runs.rule) == set(exp5.RULES) and (runs.traversals > 0).all()
    floors = pd.read_csv(tmp_path / "exp5_floors.csv")
    assert set(floors.floor) == {f for f, _ in exp5.FLOORS_B}
    assert len(floors) == sum(len(sizes) for _, sizes in exp5.FLOORS_B) * len(exp5.RULES_B)
    pibt = floors[floors.rule == "pibt"]
    assert pibt.longest_stall_s.notna().all() and floors[floors.rule == "reserve"].longest_stall_s.isna().all()
    assert (floors.traversals > 0).all()
    md = (tmp_path / "exp5_traffic.md").read_text()
    assert "Part B" in md and "lifts / 10k traversals" in md
    admission = pd.read_csv(tmp_path / "exp5_admission.csv")
    assert len(admission) == sum(len(sizes) for _, sizes in exp5.FLOORS_C) * len(exp5.ADMISSION_C)
    assert set(admission.admission) == set(exp5.ADMISSION_C) and (admission.traversals > 0).all()
    assert "Part C" in md and "tasks / h auto : none" in md
    section = exp5.summary(tmp_path)
    assert "lifts per 10,000 traversals" in section["headline_md"] and section["order"] == 5
    assert "admission `auto`" in section["headline_md"]
