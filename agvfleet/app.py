"""The live page: Mesa 3.5's SolaraViz on the fleet (``agvfleet serve [SCENARIO] [--port N]``).

The sidebar holds Mesa's controls (reset, play / pause, step, the play interval) and the
model's parameters -- scenario (a built-in, the file ``serve`` was given, or a path typed in),
policy, estimator, fleet size, seed and simulated seconds per step; *reset* makes a new
:class:`agvfleet.live.LiveFleet` from them. The page shows:

* the floor to scale (:func:`agvfleet.drawing.floor_image`: nodes by kind, one-way arrows)
  with every AGV on it (:func:`agvfleet.live.fleet_svg`: coloured by reported SoC, shaped by
  state, its way drawn faintly; each port's queue of released tasks as a red number);
* the clock and the counters (tasks done / open / failed, halts, lifts, re-assignments);
* plots over time: tasks done and open, mean lead time, the fleet's waiting share;
* the coordinator's estimate against the observed time for an arc and AGV picked from the
  busiest arcs -- the paper's Figure 5/6, live.

Solara comes with the ``viz`` extra (``pip install 'agvfleet[viz]'``); without it this
module still imports (``Page`` is None) and ``agvfleet serve`` says what to install. Every
script and style comes from installed packages (``solara-assets``): the page needs no network.

Example
-------
>>> from agvfleet.live import LiveFleet
>>> model_params()["policy"]["values"]
["(scenario's)", 'euclidean', 'static', 'estimated']
>>> counters_html(LiveFleet(name="paper-fig", seed=1)).count('class="counter"')
7
"""

from __future__ import annotations

import html
import os
from typing import Any

from agvfleet.domain import TaskStatus
from agvfleet.live import SCENARIO_ENV, LiveFleet, arc_series, fleet_svg, floor_png_b64

try:  # the viz extra
    import solara
except ImportError:  # pragma: no cover - the core install
    solara = None

__all__ = ["Page", "model_params", "counters_html", "components", "time_figure", "VIZ_MISSING"]

#: What ``agvfleet serve`` says when the page's packages are not installed.
VIZ_MISSING = "the live page needs Solara: pip install 'agvfleet[viz]' (or make test, which installs it)"
#: While the model plays, a plot is drawn again at most this often (wall seconds).
PLOT_EVERY_S = 1.0
_LEGEND = ("circle idle · triangle to pickup · square loaded · diamond charging · cross halted; "
           "colour: reported SoC (red empty, green full); lines: the way each AGV means to take; "
           "red numbers: tasks waiting at a port")


def model_params() -> dict[str, Any]:
    """The page's controls, in Mesa's format (``agvfleet serve SCENARIO`` adds that scenario)."""
    from mesa.visualization import Slider

    from agvfleet.estimators import names
    from agvfleet.scenario import builtin_names

    served = os.environ.get(SCENARIO_ENV, "")
    choices = ([served] if served and served not in builtin_names() else []) + builtin_names()
    keep = "(scenario's)"
    return {
        "name": {"type": "Select", "value": served or "grid-small", "values": choices, "label": "scenario"},
        "file": {"type": "InputText", "value": "", "label": "scenario file (a path; wins over the list)"},
        "policy": {"type": "Select", "value": keep, "values": [keep, "euclidean", "static", "estimated"],
                   "label": "policy"},
        "estimator": {"type": "Select", "value": keep, "values": [keep, *names()], "label": "estimator"},
        "fleet": Slider("fleet size (0: the scenario's)", value=0, min=0, max=200, step=1),
        "seed": {"type": "InputText", "value": "", "label": "seed (blank: the scenario's)"},
        "step_s": Slider("simulated seconds per step", value=5, min=1, max=60, step=1),
    }


def counters_html(model: LiveFleet) -> str:
    """The clock and the counters as HTML (each number in a ``span.counter`` with its name)."""
    events = [e.kind for e in model.records.events]
    failed = sum(1 for t in model.tasks if t.status == TaskStatus.FAILED)
    values = [("time-s", "time", f"{model.env.now:.1f} s"), ("done", "tasks done", model.completed_tasks),
              ("open", "tasks open", _open(model)), ("failed", "failed", failed), ("halts", "halts", model.halts),
              ("lifts", "lifts", events.count("lift")),
              ("reassignments", "re-assignments", model.coordinator.reassignments)]
    cells = "".join(f'<div><span class="label">{label}</span> <span class="counter" data-name="{key}">{value}</span>'
                    "</div>" for key, label, value in values)
    head = (f'<div class="agvfleet-clock" data-time-s="{model.env.now:.3f}"><b>{html.escape(model.label)}</b>: '
            f'{len(model.agvs)} AGVs, policy {model.config.policy}, traffic {model.config.traffic}</div>')
    problem = (f'<div class="problem" style="color:#b00000">{html.escape(model.problem)} '
               "(the default scenario runs instead)</div>" if model.problem else "")
    return f'<div class="agvfleet-counters" style="font-size:14px">{head}{problem}{cells}</div>'


def _open(model: LiveFleet) -> int:
    from agvfleet.live import open_tasks

    return open_tasks(model)


# ------------------------------------------------------------------ components
# Plain functions of the model: Mesa wraps each in a component that re-renders on every step.
def FleetView(model: LiveFleet) -> Any:
    """The floor's picture with the fleet laid over it, scaled together to fill the panel (the
    picture's text does not change from step to step, so it crosses the wire once)."""
    box = "position:absolute;left:0;top:0;width:100%;height:100%"
    with solara.Div(style="height:100%;display:flex;flex-direction:column;background:white") as root:
        solara.Text(_LEGEND, style={"font-size": "11px", "color": "#555", "padding": "4px"})
        with solara.Div(style="flex:1 1 auto;min-height:200px;position:relative"):
            solara.HTML(tag="div", unsafe_innerHTML=f'<img alt="floor" src="data:image/png;base64,{floor_png_b64(model)}" '
                                                    'style="width:100%;height:100%;object-fit:contain">', style=box)
            solara.HTML(tag="div", unsafe_innerHTML=fleet_svg(model), style=box)
    return root


def Counters(model: LiveFleet) -> Any:
    """The clock and the counters."""
    with solara.Card("Fleet") as card:
        solara.HTML(tag="div", unsafe_innerHTML=counters_html(model))
    return card


def ArcEstimate(model: LiveFleet) -> Any:
    """Estimate against observed time for one arc and one AGV (by default the arc busiest when the
    plot first had one, and the AGV that drove it most; both stay until picked otherwise)."""
    picked_arc, set_arc = solara.use_state("")
    picked_agv, set_agv = solara.use_state("")
    arcs = [f"{u} -> {v}" for u, v in model.arc_log.busiest(40)]
    with solara.Card("Estimate against observed") as card:
        if not arcs:
            solara.Text("no traversal yet: step or play")
            return card
        sticky = model.__dict__.setdefault("_arc_default", arcs[0])
        arc_text = picked_arc if picked_arc in arcs else sticky if sticky in arcs else arcs[0]
        arc = tuple(arc_text.split(" -> "))
        drivers = _drivers(model, arc)
        agv = picked_agv if picked_agv in drivers else drivers[0]
        solara.Select("arc (busiest first)", value=arc_text, values=arcs if arc_text in arcs else [arc_text, *arcs], on_value=set_arc)
        solara.Select("AGV", value=agv, values=drivers, on_value=set_agv)
        s = arc_series(model, arc, agv)
        version = (len(s["end_s"]), round(s["estimate_now_s"], 6))
        png = picture(model, f"arc {arc_text} {agv}", version, lambda: arc_figure(model, arc, agv, s))
        solara.Image(png, width="100%")
    return card


def arc_figure(model: LiveFleet, arc: tuple[str, ...], agv: str, s: dict) -> Any:
    """One AGV on one arc: the times it took, the estimate before each, the estimate now."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 3.2), dpi=80)
    fig.subplots_adjust(left=0.12, right=0.97, top=0.9, bottom=0.15)
    ax = fig.subplots()
    ax.plot(s["end_s"], s["observed_s"], "o", ms=4, label="observed")
    ax.plot(s["end_s"], s["predicted_s"], "-", marker=".", label="estimate before it")
    ax.axhline(s["estimate_now_s"], ls="--", color="#555", lw=1, label="estimate now")
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("traversal time (s)")
    ax.set_title(f"{agv} on {arc[0]} -> {arc[1]} ({model.config.policy}, {model.config.estimator})", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    return fig


def _drivers(model: LiveFleet, arc: tuple[str, ...]) -> list[str]:
    counts: dict[str, int] = {}
    for k in model.arc_log.rows.get(arc, []):
        agv = model.records.traversals[k].agv_id
        counts[agv] = counts.get(agv, 0) + 1
    return sorted(counts, key=lambda a: (-counts[a], a))


def time_figure(model: LiveFleet) -> Any:
    """Tasks done and open, mean lead time and the fleet's waiting share over simulated time, as one
    matplotlib figure of three panels (one picture a step, not three)."""
    from matplotlib.figure import Figure

    frame = model.datacollector.get_model_vars_dataframe()
    fig = Figure(figsize=(6, 5.2), dpi=80)
    fig.subplots_adjust(left=0.14, right=0.97, top=0.97, bottom=0.1, hspace=0.12)
    top, middle, bottom = fig.subplots(3, 1, sharex=True)
    t = frame["time_s"]
    top.plot(t, frame["tasks done"], color="tab:green", label="tasks done")
    top.plot(t, frame["tasks open"], color="tab:orange", label="tasks open")
    top.legend(fontsize=7, loc="upper left")
    middle.plot(t, frame["mean lead time (s)"], color="tab:blue")
    middle.set_ylabel("mean lead\ntime (s)", fontsize=8)
    bottom.plot(t, 100.0 * frame["waiting share"], color="tab:red")
    bottom.set_ylabel("waiting\nshare (%)", fontsize=8)
    bottom.set_ylim(bottom=0.0)
    bottom.set_xlabel("simulated time (s)")
    for ax in (top, middle, bottom):
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    return fig


def TimePlots(model: LiveFleet) -> Any:
    """The plots over time (redrawn at most once a second while the model plays)."""
    rows = len(model.datacollector.model_vars["time_s"])
    with solara.Card("Over time") as card:
        solara.Image(picture(model, "time", rows, lambda: time_figure(model)), width="100%")
    return card


def picture(model: LiveFleet, name: str, version: Any, draw: Any, every_s: float = PLOT_EVERY_S) -> bytes:
    """PNG bytes of the figure ``draw()`` makes, drawn again when ``version`` changed and at least
    ``every_s`` (wall) seconds have passed since the last drawing: a picture costs a tenth of a second
    or more, a step of the model a few milliseconds."""
    import io
    import time

    cache = model.__dict__.setdefault("_pictures", {})
    hit = cache.get(name)
    now = time.monotonic()
    if hit is None or (hit[0] != version and now - hit[1] >= every_s):
        buffer = io.BytesIO()
        draw().savefig(buffer, format="png")
        cache[name] = (version, now, buffer.getvalue())
    return cache[name][2]


def components() -> list:
    """The page's panels, in Mesa's format (plain functions of the model; Mesa re-renders them on
    every step). The plots are matplotlib figures drawn on the server: Mesa's Altair plots would
    load Vega from a CDN (Solara asks for ``vega@5``, and ``solara-assets`` ships ``vega@5.21.0``)."""
    return [FleetView, Counters, TimePlots, ArcEstimate]


if solara is not None:
    @solara.component
    def Page() -> Any:
        """The page: one per browser session, each with its own model."""
        from mesa.visualization import SolaraViz

        model = solara.use_memo(LiveFleet, [])
        return SolaraViz(model, components=components(), model_params=model_params(),
                         name="agvfleet: the fleet, live", play_interval=50)
else:  # pragma: no cover - the core install
    Page = None
