"""Experiment VI (range-aware dispatch) at a tiny size: files, and no halt with range awareness."""

from __future__ import annotations

import pandas as pd

from experiments import exp_energy
from experiments.report import validate_section


def test_exp_energy_tiny(tmp_path):
    written = exp_energy.run(tmp_path, workers=0, plan=(1, 3600.0), floors=("hotel",))
    assert [p.name for p in written] == list(exp_energy.FILES)
    runs = pd.read_csv(tmp_path / "exp_energy.csv")
    assert len(runs) == len(exp_energy.VEHICLES) * len(exp_energy.POLICIES) * 2
    assert runs[runs.range_aware].halts.sum() == 0
    assert runs[~runs.range_aware].halts.sum() > 0  # the blind rule does halt on this floor
    md = (tmp_path / "exp_energy.md").read_text()
    assert "halts / 1,000 tasks" in md and "| hotel | paper | estimated |" in md
    section = validate_section(exp_energy.summary(tmp_path), tmp_path)
    assert "halts in" in section["headline_md"] and section["order"] == 6
