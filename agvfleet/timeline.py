"""A run at a glance: one lane per AGV, coloured by what it did over time (``timeline.png``).

The states come from the run's own records only (so the same picture can be made from a
run folder): a traversal is *waiting* from its ``start_s`` until its drive began
(``end_s - observed_s``) and *driving* after, *loaded* when it served a task already picked up;
*loading* and *unloading* run from the AGV's arrival at the port (or the assignment, if it
stood there already) until the task's ``pickup_s`` / ``dropoff_s``; *charging* from
``charge_start`` to ``charge_end``; *halted* from the ``halt`` on; *broken* from a
``breakdown`` to its ``repaired`` (or the end); a ``wait`` event that no traversal followed is
waiting too; the rest is *idle*. Halts, breakdowns, operator lifts and re-assignments are
marked on their lanes. Up to :data:`MAX_LANES` lanes; beyond, an even
sample of the fleet (the title says so).

Example
-------
>>> from agvfleet.model import FleetModel
>>> from agvfleet.scenario import load_builtin
>>> result = FleetModel(load_builtin("paper-fig"), seed=1).run()
>>> spans = state_spans(result.traversals, result.tasks, result.events, result.summary["sim_time_s"])
>>> sorted(set(spans.state))
['driving empty', 'driving loaded', 'loading', 'unloading', 'waiting']
>>> timeline_png(result)[:4]
b'\\x89PNG'
"""

from __future__ import annotations

import io
import math
import re
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["state_spans", "marks", "draw_timeline", "timeline_png", "lanes", "STATE_COLOURS", "MAX_LANES"]

#: The lanes' colours, in drawing order (idle is the lane's background).
STATE_COLOURS = {
    "driving empty": "#9ecae1", "driving loaded": "#2171b5", "waiting": "#fd8d3c", "loading": "#74c476",
    "unloading": "#238b45", "charging": "#ffd92f", "halted": "#252525", "broken": "#a50f15",
}
IDLE_COLOUR = "#f0f0f0"
#: At most this many lanes; a larger fleet is shown by an even sample of it.
MAX_LANES = 50
_MARKS = {"halt": ("X", "#d7191c", "halt"), "breakdown": ("P", "#a50f15", "breakdown"),
          "lift": ("^", "#000000", "operator lift"), "reassign": ("D", "#7b3294", "re-assigned")}
_SPAN_COLUMNS = ["agv_id", "start_s", "end_s", "state"]


#: In a ``wait`` event's detail: the start of the arc the wait preceded (an arc in flight at the end).
_DROVE_FROM = re.compile(r"then it drove \S+ from ([0-9.]+) s")

def _natural(text: str) -> tuple:
    return tuple(int(p) if p.isdecimal() else p for p in re.split(r"(\d+)", str(text)))


def state_spans(traversals: pd.DataFrame, tasks: pd.DataFrame, events: pd.DataFrame, end_s: float) -> pd.DataFrame:
    """Each AGV's busy spans ``agv_id, start_s, end_s, state`` (idle is what is left)."""
    spans: list[tuple] = []
    trav = traversals.sort_values(["agv_id", "end_s"], kind="stable")
    drive = trav.end_s - trav.observed_s
    picked = dict(zip(tasks.task_id.astype(str), tasks.pickup_s))
    for agv, start, begin, end, task, wait in zip(trav.agv_id, trav.start_s, drive, trav.end_s,
                                                  trav.task_id.fillna("").astype(str), trav.wait_s):
        if wait > 0 and begin > start:
            spans.append((agv, start, begin, "waiting"))
        loaded = task != "" and picked.get(task, math.nan) <= begin + 1e-9
        spans.append((agv, begin, end, "driving loaded" if loaded else "driving empty"))
    spans += _port_spans(trav, tasks)
    spans += _event_spans(events, end_s)
    frame = pd.DataFrame.from_records(spans, columns=_SPAN_COLUMNS)
    frame = frame[frame.end_s > frame.start_s]
    return frame.sort_values(["agv_id", "start_s", "end_s"], kind="stable").reset_index(drop=True)


def _port_spans(trav: pd.DataFrame, tasks: pd.DataFrame) -> list[tuple]:
    """Loading and unloading: from the AGV's last arrival (or the assignment, if later) to the
    task's pickup / dropoff -- an AGV loads as soon as it reaches the port."""
    arrivals = {agv: g.end_s.to_numpy() for agv, g in trav.groupby("agv_id")}
    spans = []
    for agv, assigned_s, pickup_s, dropoff_s in zip(tasks.agv_id, tasks.assigned_s, tasks.pickup_s, tasks.dropoff_s):
        if not isinstance(agv, str) or not agv:
            continue
        ends = arrivals.get(agv, np.empty(0))
        for done_s, state in ((pickup_s, "loading"), (dropoff_s, "unloading")):
            if not math.isfinite(done_s):
                continue
            k = int(np.searchsorted(ends, done_s + 1e-9)) - 1  # the last arrival before it
            came = ends[k] if k >= 0 else -math.inf
            begin = max(came, assigned_s if math.isfinite(assigned_s) else -math.inf)
            if math.isfinite(begin):
                spans.append((agv, float(begin), float(done_s), state))
    return spans


def _event_spans(events: pd.DataFrame, end_s: float) -> list[tuple]:
    """Charging (start -> end), halted (halt -> the end), broken (breakdown -> repaired, or the
    end) and waits that no traversal followed."""
    spans = []
    charging: dict[str, float] = {}
    broken: dict[str, float] = {}
    for time_s, kind, agv, detail in zip(events.time_s, events.kind, events.agv_id.fillna("").astype(str),
                                         events.detail.fillna("").astype(str)):
        if kind == "charge_start":
            charging[agv] = time_s
        elif kind == "charge_end" and agv in charging:
            spans.append((agv, charging.pop(agv), time_s, "charging"))
        elif kind == "halt":
            spans.append((agv, time_s, end_s, "halted"))
        elif kind == "breakdown":
            broken[agv] = time_s
        elif kind == "repaired" and agv in broken:
            spans.append((agv, broken.pop(agv), time_s, "broken"))
        elif kind == "wait":
            waited = float(detail.split(" s", 1)[0]) if detail else 0.0
            until = _DROVE_FROM.search(detail)  # a wait before an arc still driven at the end: it ended then
            end = float(until.group(1)) if until else time_s
            spans.append((agv, end - waited, end, "waiting"))
    spans += [(agv, start, end_s, "charging") for agv, start in charging.items()]
    spans += [(agv, start, end_s, "broken") for agv, start in broken.items()]
    return spans


def marks(events: pd.DataFrame, assignments: pd.DataFrame) -> pd.DataFrame:
    """``time_s, agv_id, kind`` of each halt, breakdown, lift and re-assignment (on the AGV that
    got the task and the one that lost it)."""
    rows = [(t, a, k) for t, k, a in zip(events.time_s, events.kind, events.agv_id)
            if k in ("halt", "breakdown", "lift")]
    re_ = assignments[assignments.kind == "reassign"]
    rows += [(t, a, "reassign") for t, a in zip(re_.time_s, re_.agv_id)]
    rows += [(t, a, "reassign") for t, a in zip(re_.time_s, re_.previous_agv_id) if isinstance(a, str) and a]
    return pd.DataFrame.from_records(rows, columns=["time_s", "agv_id", "kind"])


def lanes(agv_ids: list[str], max_lanes: int = MAX_LANES) -> list[str]:
    """The AGVs that get a lane, in natural order: all, or an even sample of ``max_lanes``.

    >>> lanes([f"AGV{i}" for i in range(1, 101)], 4)
    ['AGV1', 'AGV34', 'AGV67', 'AGV100']
    """
    ids = sorted(set(agv_ids), key=_natural)
    if len(ids) <= max_lanes:
        return ids
    picks = np.rint(np.linspace(0, len(ids) - 1, max_lanes)).astype(int)
    return [ids[k] for k in picks]


def draw_timeline(spans: pd.DataFrame, mark_rows: pd.DataFrame, agv_ids: list[str], end_s: float,
                  ax: Any = None, title: str | None = None) -> Any:
    """Draw the lanes onto ``ax`` (a new figure's when None) and return it."""
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Patch

    shown = lanes(agv_ids)
    if ax is None:
        ax = _new_axes(len(shown))
    lane = {a: k for k, a in enumerate(shown)}
    ax.barh(range(len(shown)), [end_s] * len(shown), left=0.0, height=0.8, color=IDLE_COLOUR, zorder=0)
    inside = spans[spans.agv_id.isin(lane)]
    for state, colour in STATE_COLOURS.items():
        part = inside[inside.state == state]
        y = part.agv_id.map(lane).to_numpy(dtype=float)
        x0, x1 = part.start_s.to_numpy(dtype=float), part.end_s.to_numpy(dtype=float)
        boxes = np.stack([np.c_[x0, y - 0.4], np.c_[x1, y - 0.4], np.c_[x1, y + 0.4], np.c_[x0, y + 0.4]], axis=1)
        ax.add_collection(PolyCollection(boxes, facecolors=colour, edgecolors="none", zorder=1))
    handles = [Patch(color=IDLE_COLOUR, label="idle")] + [Patch(color=c, label=s) for s, c in STATE_COLOURS.items()]
    for kind, (marker, colour, label) in _MARKS.items():
        part = mark_rows[(mark_rows.kind == kind) & mark_rows.agv_id.isin(lane)]
        ax.scatter(part.time_s, part.agv_id.map(lane), marker=marker, color=colour, s=28, zorder=3, label=label,
                   edgecolors="white", linewidths=0.5)
    extra, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + extra, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    ax.set_yticks(range(len(shown)), shown, fontsize=max(4, min(8, 400 // max(len(shown), 1))))
    ax.set_ylim(len(shown) - 0.5, -0.5)
    ax.set_xlim(0.0, max(end_s, 1e-9))
    ax.set_xlabel("simulated time (s)")
    sampled = f" (an even sample of {len(shown)} of {len(set(agv_ids))} AGVs)" if len(shown) < len(set(agv_ids)) else ""
    ax.set_title((title or "what each AGV did") + sampled, fontsize=9)
    return ax


def _new_axes(n_lanes: int) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 1.2 + 0.22 * max(n_lanes, 3)))
    FigureCanvasAgg(fig)
    return fig.add_subplot(1, 1, 1)


def timeline_png(result: Any, dpi: int = 110) -> bytes:
    """``timeline.png`` of a :class:`agvfleet.records.RunResult`: the same run gives the same bytes."""
    summary = result.summary
    end_s = float(summary.get("sim_time_s") or 0.0)
    spans = state_spans(result.traversals, result.tasks, result.events, end_s)
    agv_ids = list(summary.get("agvs", {})) or sorted(set(result.traversals.agv_id))
    title = f"{summary.get('scenario', 'run')}: what each AGV did ({summary.get('policy', '')} policy)"
    ax = draw_timeline(spans, marks(result.events, result.assignments), agv_ids, end_s, title=title)
    buffer = io.BytesIO()
    ax.figure.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None}, bbox_inches="tight")
    return buffer.getvalue()
