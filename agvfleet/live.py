"""The live page's model and picture -- no Solara here (:mod:`agvfleet.app` is the page).

:class:`LiveFleet` is a :class:`~agvfleet.model.FleetModel` made from the page's controls
(keyword arguments only, so Mesa's SolaraViz can make a new one on *reset*): a built-in
scenario or a scenario file, policy, estimator, fleet size, seed and seconds per step. It
also collects what the page plots (tasks done and open, mean lead time, waiting share) and
keeps a log of each arc's traversals for the estimate-against-observed plot.

:func:`fleet_svg` draws the fleet over the floor's picture (:func:`agvfleet.drawing.floor_image`,
made once per model): every AGV a marker coloured by the SoC it last reported and shaped
by what it does (circle idle, triangle to pickup, square loaded, diamond charging, cross
halted), the way it means to take drawn faintly (the traffic rule's ``way``), and each port's
queue of released tasks.

Example
-------
>>> model = LiveFleet(name="paper-fig", seed=1)
>>> model.step(); model.env.now
5.0
>>> svg = fleet_svg(model)
>>> svg.count('class="agv ') == len(model.agvs)
True
"""

from __future__ import annotations

import html
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mesa
import numpy as np
from mesa.experimental.scenarios import Scenario as MesaScenario

from agvfleet.domain import AgvState, TaskStatus
from agvfleet.drawing import FloorImage, floor_image, soc_colours
from agvfleet.model import FleetModel
from agvfleet.records import TraversalRow
from agvfleet.scenario import (Scenario, ScenarioError, builtin_names, builtin_yaml, load_scenario,
                               parse_scenario)

__all__ = ["LiveFleet", "fleet_svg", "agv_marks", "arc_series", "floor_png_b64", "page_scenario", "STATE_GROUPS",
           "SCENARIO_ENV", "ArcLog"]

#: ``agvfleet serve SCENARIO`` hands the page its scenario through this environment variable.
SCENARIO_ENV = "AGVFLEET_SCENARIO"
DEFAULT_SCENARIO = "grid-small"
#: What the page shows for each AGV state: the five marker kinds.
STATE_GROUPS = {
    AgvState.IDLE: "idle", AgvState.TO_PICKUP: "to pickup", AgvState.LOADING: "loaded",
    AgvState.TO_DROPOFF: "loaded", AgvState.UNLOADING: "loaded", AgvState.TO_CHARGER: "charging",
    AgvState.CHARGING: "charging", AgvState.HALTED: "halted",
    AgvState.BROKEN: "halted",
}
_FROM_SCENARIO = "(scenario's)"


def page_scenario(name: str, fleet: int = 0) -> Scenario:
    """The scenario ``name`` (a built-in's name or a scenario file), with ``fleet`` > 0 generated
    AGVs in place of its own fleet (their SoC spread as the scenario's was). Bad input raises
    :class:`ScenarioError`.

    >>> len(page_scenario("grid-small", fleet=3).vehicles(np.random.default_rng(0)))
    3
    """
    from agvfleet import yamlio

    if name in builtin_names():
        text, source, base = builtin_yaml(name), f"<builtin {name}>", None
        scenario = parse_scenario(yamlio.load(text), source)
    else:
        scenario = load_scenario(name)
        source, base = scenario.source, os.path.dirname(name) or "."
        text = Path(name).read_text(encoding="utf-8")
    if fleet <= 0:
        return scenario
    data = yamlio.load(text)
    socs = [v.soc for v in scenario.vehicles(np.random.default_rng(0))]
    raw = data.get("fleet")
    soc = raw.get("soc", [1.0, 1.0]) if isinstance(raw, dict) else [min(socs), max(socs)]
    data["fleet"] = {"count": int(fleet), "soc": soc}
    return parse_scenario(data, source, base_dir=base)


class _MesaView(MesaScenario):
    """What Mesa's page reads as ``model.scenario``: Mesa 3.5 wants its own kind of scenario
    there (a record of model parameters) and refuses others. This one has no parameters of
    Mesa's; every other attribute reads through to agvfleet's :class:`Scenario`."""

    def __init__(self, spec: Scenario):
        super().__init__(rng=spec.seed)
        self.__dict__["_spec"] = spec

    def __getattr__(self, name: str) -> Any:
        spec = self.__dict__.get("_spec")
        if spec is None:
            raise AttributeError(name)
        return getattr(spec, name)


@dataclass
class ArcLog:
    """Completed traversals per arc (row numbers in the model's traversal records), kept up to date
    a step at a time: what the page's arc picker and estimate plot read."""

    rows: dict[tuple[str, str], list[int]]
    seen: int = 0

    def update(self, traversals: list[TraversalRow]) -> None:
        for k in range(self.seen, len(traversals)):
            row = traversals[k]
            if row.completed:
                self.rows.setdefault((row.from_, row.to), []).append(k)
        self.seen = len(traversals)

    def busiest(self, n: int = 40) -> list[tuple[str, str]]:
        """The ``n`` arcs driven most often (ties by name)."""
        return sorted(self.rows, key=lambda a: (-len(self.rows[a]), a))[:n]


class LiveFleet(FleetModel):
    """A fleet run made from the page's controls.

    Parameters
    ----------
    name : str
        A built-in scenario's name or a scenario file (default: ``$AGVFLEET_SCENARIO``, else grid-small).
    file : str
        A scenario file typed on the page; when given it wins over ``name``.
    policy, estimator : str
        Override the scenario's (``""`` or ``"(scenario's)"``: keep them).
    fleet : int
        Generated AGVs in place of the scenario's fleet (0: keep it).
    seed : int or str
        The run's seed (``""`` or -1: the scenario's).
    step_s : float
        Simulated seconds per step.

    A control that does not work (a missing file, a fleet too large for the floor) leaves
    the default scenario running and says why in :attr:`problem`.
    """

    def __init__(self, name: str = "", file: str = "", policy: str = "", estimator: str = "", fleet: int = 0,
                 seed: int | str = "", step_s: float = 5.0):
        self.problem = ""
        name = file.strip() or name or os.environ.get(SCENARIO_ENV, "") or DEFAULT_SCENARIO
        try:
            spec = page_scenario(name, int(fleet))
            overrides = {"seed": _seed(seed, spec), "policy": _given(policy), "estimator": _given(estimator)}
            spec = spec.with_overrides(**overrides)
        except (ScenarioError, ValueError, OSError) as err:
            self.problem = str(err)
            spec = page_scenario(DEFAULT_SCENARIO)
        super().__init__(spec, step_s=float(step_s))
        self.label = name
        reporters = dict(self.datacollector.model_reporters)
        reporters.update({"tasks done": lambda m: m.completed_tasks, "tasks open": open_tasks,
                          "mean lead time (s)": mean_lead_time_s, "waiting share": waiting_share})
        self.datacollector = mesa.DataCollector(model_reporters=reporters)
        self.datacollector.collect(self)
        self.arc_log = ArcLog({})
        self.image: FloorImage | None = None  # the floor's picture, made when first drawn
        self.last_node = {a.agv_id: a.node for a in self.agvs.values()}

    # Mesa's page reads ``model.scenario`` as Mesa's own record (see _MesaView)
    @property
    def scenario(self) -> Any:
        return self.__dict__.get("_view") or self.__dict__.get("_mesa_scenario")

    @scenario.setter
    def scenario(self, value: Any) -> None:
        if isinstance(value, MesaScenario):
            self.__dict__["_mesa_scenario"] = value
        else:
            self.__dict__["_view"] = _MesaView(value)

    def step(self) -> None:
        """One step of ``step_s`` simulated seconds; the page's logs follow."""
        super().step()
        self.arc_log.update(self.records.traversals)
        for agv in self.agvs.values():
            if agv.node is not None:
                self.last_node[agv.agv_id] = agv.node


def _given(value: str) -> str | None:
    value = (value or "").strip()
    return None if value in ("", _FROM_SCENARIO) else value


def _seed(value: int | str, spec: Scenario) -> int | None:
    text = str(value).strip()
    if text in ("", "-1"):
        return None
    try:
        return int(text)
    except ValueError:
        raise ScenarioError(spec.source, "seed", f"expected a whole number >= 0, got {text!r}") from None


# ------------------------------------------------------------------ reporters
def open_tasks(model: FleetModel) -> int:
    """Tasks released and not ended yet."""
    now = model.env.now
    return sum(1 for t in model.tasks if t.release_s <= now and not t.ended)


def mean_lead_time_s(model: FleetModel) -> float:
    """Mean release -> dropoff time of the tasks completed so far (nan before the first)."""
    lead = [t.dropoff_s - t.release_s for t in model.tasks if t.status == TaskStatus.COMPLETED]
    return math.fsum(lead) / len(lead) if lead else math.nan


def waiting_share(model: FleetModel) -> float:
    """The fleet's time spent waiting for nodes, as a share of all its time so far."""
    now = model.env.now
    if now <= 0 or not model.agvs:
        return 0.0
    waited = 0.0
    for a in model.agvs.values():
        waited += a.wait_s + a.unreported_wait_s + (now - a.waiting_since if a.waiting_since is not None else 0.0)
    return waited / (now * len(model.agvs))


# ------------------------------------------------------------------ the picture
@dataclass(frozen=True)
class Mark:
    """One AGV as the page draws it (pixels of the floor's picture)."""

    agv_id: str
    col: float
    row: float
    group: str
    soc: float
    colour: str
    way: list[tuple[float, float]]
    task_id: str


def agv_marks(model: LiveFleet) -> list[Mark]:
    """Every AGV (also one off the floor, at the node it was last on), its route in pixels."""
    image = _image(model)
    xy = model.floor.graph.nodes
    agvs = sorted(model.agvs.values(), key=lambda a: a.agv_id)
    colours = soc_colours([a.reported_soc for a in agvs])
    rule = model.traffic_rule
    marks = []
    for agv, colour in zip(agvs, colours):
        node = agv.node if agv.node is not None else model.last_node[agv.agv_id]
        col, row = image.to_px(xy[node]["x"], xy[node]["y"])
        way = [image.to_px(xy[n]["x"], xy[n]["y"]) for n in rule.way(agv.agv_id)]
        marks.append(Mark(agv.agv_id, float(col), float(row), STATE_GROUPS[agv.state], agv.reported_soc, colour,
                          way, agv.task.task_id if agv.task is not None else ""))
    return marks


def _image(model: LiveFleet) -> FloorImage:
    if model.image is None:
        model.image = floor_image(model.floor, dpi=90)
    return model.image


def floor_png_b64(model: LiveFleet) -> str:
    """The floor's picture as base64 text (made once per model)."""
    if getattr(model, "_png_b64", None) is None:
        import base64

        model._png_b64 = base64.b64encode(_image(model).png).decode("ascii")
    return model._png_b64


def _shape(mark: Mark, r: float) -> str:
    x, y = mark.col, mark.row
    attrs = (f'class="agv {mark.group.replace(" ", "-")}" data-agv="{html.escape(mark.agv_id)}" '
             f'fill="{mark.colour}" stroke="#222" stroke-width="1"')
    tip = (f"<title>{html.escape(mark.agv_id)}: {mark.group}, SoC {mark.soc:.0%}"
           f"{', ' + html.escape(mark.task_id) if mark.task_id else ''}</title>")
    if mark.group == "idle":
        return f'<circle cx="{x:.1f}" cy="{y:.1f}" r="{r:.1f}" {attrs}>{tip}</circle>'
    if mark.group == "to pickup":
        pts = [(x, y - r * 1.2), (x - r * 1.1, y + r * 0.8), (x + r * 1.1, y + r * 0.8)]
    elif mark.group == "loaded":
        pts = [(x - r, y - r), (x + r, y - r), (x + r, y + r), (x - r, y + r)]
    elif mark.group == "charging":
        pts = [(x, y - r * 1.3), (x + r * 1.3, y), (x, y + r * 1.3), (x - r * 1.3, y)]
    else:  # halted: a cross
        a, b = r * 1.2, r * 0.45
        pts = [(x - a, y - a + b), (x - a + b, y - a), (x, y - b), (x + a - b, y - a), (x + a, y - a + b), (x + b, y),
               (x + a, y + a - b), (x + a - b, y + a), (x, y + b), (x - a + b, y + a), (x - a, y + a - b), (x - b, y)]
    points = " ".join(f"{px:.1f},{py:.1f}" for px, py in pts)
    return f'<polygon points="{points}" {attrs}>{tip}</polygon>'


def fleet_svg(model: LiveFleet) -> str:
    """An SVG, the size of the floor's picture, to lay over it: routes, port queues, AGVs."""
    image = _image(model)
    marks = agv_marks(model)
    r = image.marker_px(model.floor)
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {image.width_px} {image.height_px}" '
             f'class="fleet" data-time-s="{model.env.now:.3f}" style="width:100%;height:100%">', '<g class="routes">']
    for mark in marks:
        if len(mark.way) > 1:
            points = " ".join(f"{c:.1f},{w:.1f}" for c, w in mark.way)
            parts.append(f'<polyline points="{points}" fill="none" stroke="{mark.colour}" stroke-opacity="0.45" '
                         f'stroke-width="{max(1.5, r * 0.5):.1f}" stroke-linejoin="round"/>')
    parts.append('</g><g class="queues">')
    xy = model.floor.graph.nodes
    for node, port in sorted(model.ports.items()):
        n = len(port.queue)
        if n:
            col, row = image.to_px(xy[node]["x"], xy[node]["y"])
            parts.append(f'<text class="queue" data-port="{html.escape(node)}" x="{col + r + 2:.1f}" '
                         f'y="{row - r - 2:.1f}" font-size="{max(9.0, 1.6 * r):.0f}" fill="#b00000" '
                         f'font-weight="bold">{n}</text>')
    parts.append('</g><g class="agvs">')
    parts.extend(_shape(mark, r) for mark in marks)
    parts.append("</g></svg>")
    return "".join(parts)


def arc_series(model: LiveFleet, arc: tuple[str, str], agv_id: str) -> dict[str, np.ndarray | float]:
    """What the estimate plot shows for one AGV on one arc: when each traversal ended, the time it
    took, the coordinator's estimate before it (``predicted_s``), and its estimate now.

    >>> m = LiveFleet(name="paper-fig", seed=1)
    >>> for _ in range(6): m.step()
    >>> arc = m.arc_log.busiest(1)[0]
    >>> agv = m.records.traversals[m.arc_log.rows[arc][0]].agv_id
    >>> s = arc_series(m, arc, agv)
    >>> len(s["end_s"]) == len(s["observed_s"]) >= 1, s["estimate_now_s"] > 0
    (True, True)
    """
    rows = [model.records.traversals[k] for k in model.arc_log.rows.get(arc, [])]
    rows = [r for r in rows if r.agv_id == agv_id]
    return {"end_s": np.array([r.end_s for r in rows], dtype=float),
            "observed_s": np.array([r.observed_s for r in rows], dtype=float),
            "predicted_s": np.array([r.predicted_s for r in rows], dtype=float),
            "estimate_now_s": float(model.coordinator.costs.arc_cost_s(agv_id, *arc))}
