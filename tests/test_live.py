"""The live page's model and picture (no browser here; tests/test_page.py drives the page)."""

from __future__ import annotations

import re

import pytest

from agvfleet.live import LiveFleet, agv_marks, arc_series, fleet_svg, page_scenario


def test_the_controls_make_the_model():
    model = LiveFleet(name="grid-small", policy="euclidean", estimator="rls", fleet=5, seed="11", step_s=2)
    assert len(model.agvs) == 5 and model.config.policy == "euclidean" and model.scenario.seed == 11
    assert model.config.estimator == "rls" and model.step_s == 2.0 and not model.problem
    model.step()
    assert model.env.now == 2.0
    kept = LiveFleet(name="grid-small", policy="(scenario's)")
    assert len(kept.agvs) == 8 and kept.config.policy == "estimated" and kept.scenario.seed == 3


@pytest.mark.parametrize("kwargs, says", [
    ({"file": "/no/such.yaml"}, "no such file"),
    ({"name": "grid-small", "fleet": 500}, "fleet"),
    ({"name": "grid-small", "seed": "x"}, "seed"),
    ({"name": "grid-small", "policy": "fastest"}, "policy"),
])
def test_a_control_that_does_not_work_says_why_and_the_default_runs(kwargs, says):
    model = LiveFleet(**kwargs)
    assert says in model.problem and model.scenario.name == "grid-small" and len(model.agvs) == 8


def test_a_scenario_file_with_a_larger_fleet(tmp_path):
    from agvfleet.scenario import builtin_yaml

    path = tmp_path / "s.yaml"
    path.write_text(builtin_yaml("agv6-swap"))
    assert len(page_scenario(str(path)).vehicles(None)) == len(LiveFleet(file=str(path)).agvs)
    assert len(LiveFleet(file=str(path), fleet=9).agvs) == 9


def test_every_agv_is_one_marker_shaped_by_state_with_its_way():
    model = LiveFleet(name="grid-small", seed="3")
    for _ in range(8):
        model.step()
    svg = fleet_svg(model)
    agvs = re.findall(r'class="agv ([a-z-]+)" data-agv="([^"]+)"', svg)
    assert sorted(a for _, a in agvs) == sorted(model.agvs)
    marks = {m.agv_id: m for m in agv_marks(model)}
    for group, agv in agvs:
        assert group == marks[agv].group.replace(" ", "-")
    moving = [m for m in marks.values() if m.group in ("to pickup", "loaded") and len(m.way) > 1]
    assert moving and svg.count("<polyline") >= len(moving)
    assert f'data-time-s="{model.env.now:.3f}"' in svg


@pytest.mark.parametrize("traffic", ["pibt", "reserve"])
def test_the_way_starts_where_the_agv_stands_and_follows_arcs(traffic):
    from agvfleet.scenario import load_builtin

    from agvfleet.model import FleetModel

    model = FleetModel(load_builtin("grid-small"), traffic=traffic, step_s=5.0)
    seen = 0
    for _ in range(20):
        model.step()
        for agv in model.agvs.values():
            way = model.traffic_rule.way(agv.agv_id)
            if len(way) > 1:
                seen += 1
                assert way[0] == agv.node
                assert all(model.floor.graph.has_edge(u, v) for u, v in zip(way, way[1:]))
                assert len(set(way)) == len(way)
    assert seen > 0


def test_mesa_can_make_the_model_again_from_the_page_controls():
    pytest.importorskip("solara", reason="the page's packages (the viz extra) are not installed")
    from mesa.visualization.solara_viz import _build_model_init_kwargs, _check_model_params, split_model_params

    from agvfleet.app import model_params

    model = LiveFleet()
    params = model_params()
    _check_model_params(model, params)  # Mesa refuses a model.scenario that is not Mesa's
    user, fixed = split_model_params(params)
    values = {**fixed, **{k: v.get("value") if isinstance(v, dict) else v.value for k, v in user.items()}}
    kwargs = _build_model_init_kwargs(model, values, add_scenario_when_empty=True, require_model_accepts_scenario=True)
    again = type(model)(**kwargs)
    assert isinstance(again, LiveFleet) and sorted(again.agvs) == sorted(model.agvs)


def test_the_estimate_plot_reads_one_agv_on_one_arc():
    model = LiveFleet(name="grid-small")
    for _ in range(30):
        model.step()
    arc = model.arc_log.busiest(1)[0]
    agv = model.records.traversals[model.arc_log.rows[arc][0]].agv_id
    s = arc_series(model, arc, agv)
    mine = [r for r in model.records.traversals if r.completed and (r.from_, r.to) == arc and r.agv_id == agv]
    assert s["observed_s"].tolist() == [r.observed_s for r in mine]
    assert s["estimate_now_s"] == model.coordinator.costs.arc_cost_s(agv, *arc)
    frame = model.datacollector.get_model_vars_dataframe()
    assert {"tasks done", "tasks open", "mean lead time (s)", "waiting share"} <= set(frame.columns)
    assert frame["tasks done"].iloc[-1] == model.completed_tasks and 0.0 <= frame["waiting share"].iloc[-1] < 1.0
