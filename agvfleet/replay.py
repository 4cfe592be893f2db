"""Replay a finished run from its own files: ``agvfleet replay RUN_DIR [--out replay.gif|replay.html]``.

A run folder (what ``agvfleet run`` writes) holds all a replay needs: ``floor.json`` (the
floor, in agvfleet's own format), ``summary.json`` (each AGV's start node and SoC),
``traversals.csv``, ``tasks.csv`` and ``events.csv``. Nothing is simulated again.

Where an AGV is at time t (:func:`positions_at`): a traversal row ``start_s, end_s,
observed_s`` means it stood at the arc's tail from ``start_s`` (waiting) until its drive
began at ``end_s - observed_s``, then moved along the arc at an even pace to reach the head
at ``end_s`` (a drive the battery did not finish stops half-way along the arc); between rows
it stands where the last one left it (after an operator lift it appears at the next row's
tail when that row begins), and from a ``towed`` event on it is off the floor. Its SoC
moves the same way between the rows' ``soc_start`` / ``soc_end`` and the charger events.

Outputs, by the name given to ``--out``: ``.gif`` (an animation, Pillow), ``.html`` (one
self-contained page: the floor picture, the frames and a small player inline -- nothing is
fetched), ``.png`` (one frame, at ``--at``). Frames are ``speed / fps`` simulated seconds
apart; the default speed plays the run (or ``--from`` .. ``--to``) in 30 seconds.

Example
-------
>>> import tempfile
>>> from agvfleet.model import run_scenario
>>> from agvfleet.scenario import load_builtin
>>> out = tempfile.mkdtemp()
>>> _ = run_scenario(load_builtin("paper-fig"), out, seed=1, figures=False)
>>> run = read_run(out)
>>> pos = positions_at(tracks(run), [0.0, 5.0])
>>> pos.x.shape == (len(run.summary["agvs"]), 2)
True
"""

from __future__ import annotations

import base64
import io
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from agvfleet.checks import is_whole
from agvfleet.drawing import FloorImage, floor_image, soc_colours
from agvfleet.records import RunResult

__all__ = ["ReplayError", "read_run", "tracks", "positions_at", "frame_times", "counters_at", "replay",
           "Tracks", "Positions", "MAX_FRAMES", "FPS", "REPLAY_S"]

#: Frames per second of a replay, and the most frames one may have.
FPS = 10
MAX_FRAMES = 3000
#: By default a replay lasts this long (s).
REPLAY_S = 30.0
_NEEDED = ("summary.json", "floor.json", "traversals.csv", "tasks.csv", "events.csv")
_SOC = re.compile(r"soc=([0-9.]+)")


class ReplayError(ValueError):
    """Bad input to a replay (one line: where and what)."""


# ------------------------------------------------------------------ reading
def read_run(run_dir: str | Path) -> RunResult:
    """The run in ``run_dir`` as a :class:`RunResult` (tables as written, the floor from floor.json)."""
    from pyarrow import ArrowException as ArrowError

    from agvfleet.floor import FloorError, ShopFloor
    from agvfleet.streaming import read_table

    folder = Path(run_dir)
    if not folder.is_dir():
        raise ReplayError(f"{folder}: not a folder (give the folder `agvfleet run --out` wrote)")
    if not (folder / "traversals.csv").is_file() and (folder / "traversals.parquet").is_file():
        suffix = "parquet"  # agvfleet run --format parquet
    else:
        suffix = "csv"
    missing = [name for name in _NEEDED if not (folder / name.replace(".csv", f".{suffix}")).is_file()]
    if missing:
        hint = " (written by agvfleet run since the replay came; run it again)" if missing == ["floor.json"] else ""
        raise ReplayError(f"{folder}: not a run folder: no {', '.join(missing)}{hint}")
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        name = str(summary.get("scenario", folder.name)) if isinstance(summary, dict) else folder.name
        floor = ShopFloor.from_spec(json.loads((folder / "floor.json").read_text(encoding="utf-8")), name=name)
        tables = {name: read_table(folder / f"{name}.{suffix}") for name in ("traversals", "tasks", "events")}
        path = folder / f"assignments.{suffix}"
        tables["assignments"] = read_table(path) if path.is_file() else \
            pd.DataFrame(columns=["time_s", "task_id", "agv_id", "previous_agv_id", "kind"])
    except (ValueError, FloorError, OSError, UnicodeDecodeError, ArrowError) as err:
        raise ReplayError(f"{folder}: cannot read the run: {' '.join(str(err).split())}") from None
    _check_columns(folder, tables)
    if not isinstance(summary, dict) or not isinstance(summary.get("agvs", {}), dict):
        raise ReplayError(f"{folder}: summary.json: not a run summary")
    return RunResult(summary=summary, floor=floor, **tables)


def _check_columns(folder: Path, tables: dict[str, pd.DataFrame]) -> None:
    need = {"traversals": ["start_s", "end_s", "agv_id", "from", "to", "observed_s", "soc_start", "soc_end",
                           "completed"],
            "tasks": ["task_id", "release_s", "dropoff_s"], "events": ["time_s", "kind", "agv_id", "detail"]}
    for name, cols in need.items():
        lost = [c for c in cols if c not in tables[name].columns]
        if lost:
            raise ReplayError(f"{folder}: {name}.csv: no column {', '.join(lost)}")


# ------------------------------------------------------------------ where the AGVs are
@dataclass
class Tracks:
    """Each AGV's position and SoC as piecewise-linear functions of time (sample points), when it
    halted and when it left the floor."""

    agv_ids: list[str]
    pos_t: list[np.ndarray]
    pos_x: list[np.ndarray]
    pos_y: list[np.ndarray]
    soc_t: list[np.ndarray]
    soc: list[np.ndarray]
    halted_s: np.ndarray
    gone_s: np.ndarray  # towed off the floor (or never placed: -inf)


@dataclass
class Positions:
    """AGVs x frames: position (cm), SoC, on the floor, halted."""

    agv_ids: list[str]
    x: np.ndarray
    y: np.ndarray
    soc: np.ndarray
    on_floor: np.ndarray
    halted: np.ndarray


def tracks(run: RunResult) -> Tracks:
    """The sample points of every AGV's track (module docstring)."""
    nodes = run.floor.graph.nodes
    agvs = run.summary.get("agvs", {})
    trav = run.traversals.sort_values(["agv_id", "end_s"], kind="stable")
    by_agv = {agv: g for agv, g in trav.groupby("agv_id", sort=False)}
    ids = sorted(set(agvs) | set(by_agv), key=_natural)
    ev = run.events
    out = Tracks(ids, [], [], [], [], [], np.full(len(ids), math.inf), np.full(len(ids), math.inf))
    for k, agv in enumerate(ids):
        rows = by_agv.get(agv)
        info = agvs.get(agv, {})
        start = info.get("start_node") or (rows["from"].iloc[0] if rows is not None and len(rows) else None)
        if start is None or start not in nodes:
            out.gone_s[k] = -math.inf
            start_xy = (math.nan, math.nan)
        else:
            start_xy = (nodes[start]["x"], nodes[start]["y"])
        t, x, y = [0.0], [start_xy[0]], [start_xy[1]]
        st, sv = [0.0], [float(info.get("start_soc", rows.soc_start.iloc[0] if rows is not None and len(rows) else 1.0))]
        if rows is not None:
            _row_samples(rows, nodes, t, x, y, st, sv)
        mine = ev[ev.agv_id == agv]
        for time_s, kind, detail in zip(mine.time_s, mine.kind, mine.detail):
            if kind in ("charge_start", "charge_end") and _SOC.search(detail):
                st.append(float(time_s))
                sv.append(float(_SOC.search(detail).group(1)))
            elif kind == "halt":
                out.halted_s[k] = min(out.halted_s[k], float(time_s))
            elif kind == "towed":
                out.gone_s[k] = min(out.gone_s[k], float(time_s))
        order = np.argsort(st, kind="stable")
        out.pos_t.append(np.array(t)), out.pos_x.append(np.array(x)), out.pos_y.append(np.array(y))
        out.soc_t.append(np.array(st)[order]), out.soc.append(np.array(sv)[order])
    return out


def _row_samples(rows: pd.DataFrame, nodes: Any, t: list, x: list, y: list, st: list, sv: list) -> None:
    """Samples of one AGV's traversal rows: (start, tail), (drive start, tail), (end, head)."""
    for start, end, u, v, obs, s0, s1, done in zip(rows.start_s, rows.end_s, rows["from"], rows["to"],
                                                    rows.observed_s, rows.soc_start, rows.soc_end, rows.completed):
        if u not in nodes or v not in nodes:
            continue
        ux, uy, vx, vy = nodes[u]["x"], nodes[u]["y"], nodes[v]["x"], nodes[v]["y"]
        if not _true(done):  # the battery died on the way: it stops half-way
            vx, vy = (ux + vx) / 2.0, (uy + vy) / 2.0
        drive = end - obs
        if (x[-1], y[-1]) != (ux, uy):  # it was carried: it appears at the tail when the row begins
            t.append(max(start, t[-1])), x.append(x[-1]), y.append(y[-1])
        t += [max(start, t[-1]), max(drive, start), end]
        x += [ux, ux, vx]
        y += [uy, uy, vy]
        st += [drive, end]
        sv += [s0, s1]


def _true(value: Any) -> bool:
    return value is True or str(value).strip().lower() in ("true", "1")


def positions_at(track: Tracks, times: Any) -> Positions:
    """Every AGV's position (cm), SoC and status at each of ``times`` (s)."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    n = len(track.agv_ids)
    x, y, soc = (np.empty((n, len(times))) for _ in range(3))
    for k in range(n):
        x[k] = np.interp(times, track.pos_t[k], track.pos_x[k])
        y[k] = np.interp(times, track.pos_t[k], track.pos_y[k])
        soc[k] = np.interp(times, track.soc_t[k], track.soc[k])
    on_floor = (times[None, :] < track.gone_s[:, None]) & np.isfinite(x)
    halted = times[None, :] >= track.halted_s[:, None]
    return Positions(track.agv_ids, x, y, soc, on_floor, halted)


def counters_at(run: RunResult, times: Any) -> dict[str, np.ndarray]:
    """Tasks done and open, halts and lifts up to each of ``times``."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    tasks, ev = run.tasks, run.events

    def upto(values: Any) -> np.ndarray:
        return np.searchsorted(np.sort(np.asarray(values, dtype=float)), times, side="right")

    done = upto(tasks.dropoff_s.dropna())
    failed = upto(ev.time_s[ev.kind == "task_failed"])
    released = upto(tasks.release_s)
    return {"done": done, "open": np.maximum(released - done - failed, 0), "halts": upto(ev.time_s[ev.kind == "halt"]),
            "lifts": upto(ev.time_s[ev.kind == "lift"])}


def frame_times(end_s: float, speed: float | None = None, from_s: float | None = None, to_s: float | None = None,
                fps: int = FPS) -> np.ndarray:
    """The frames' times: from ``from_s`` (0) to ``to_s`` (the run's end), ``speed / fps`` apart.

    >>> frame_times(100.0, speed=50.0, fps=2).tolist()
    [0.0, 25.0, 50.0, 75.0, 100.0]
    """
    lo = 0.0 if from_s is None else float(from_s)
    hi = float(end_s) if to_s is None else float(to_s)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0 or hi <= lo:
        raise ReplayError(f"--from/--to: need 0 <= from < to, got from {lo:g} s, to {hi:g} s (the run lasts {end_s:g} s)")
    if speed is None:
        speed = max((hi - lo) / REPLAY_S, 1e-6)
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
        raise ReplayError(f"--speed: must be a number > 0 (simulated seconds per second), got {speed!r}")
    dt = speed / fps
    n = int(math.floor((hi - lo) / dt + 1e-9)) + 1
    if n > MAX_FRAMES:
        raise ReplayError(f"--speed: {speed:g} gives {n} frames (at most {MAX_FRAMES}): raise --speed or narrow "
                          "--from/--to")
    return lo + dt * np.arange(n)


# ------------------------------------------------------------------ pictures
def _natural(text: str) -> tuple:
    return tuple(int(p) if p.isdecimal() else p for p in re.split(r"(\d+)", str(text)))


def _frames_px(run: RunResult, image: FloorImage, times: np.ndarray) -> tuple[Positions, np.ndarray, np.ndarray]:
    pos = positions_at(tracks(run), times)
    col, row = image.to_px(pos.x, pos.y)
    return pos, col, row


def _hud(run: RunResult, counters: dict[str, np.ndarray], k: int, t: float) -> str:
    return (f"{run.summary.get('scenario', 'run')}  t = {t:8.1f} s   done {counters['done'][k]}   "
            f"open {counters['open'][k]}   halts {counters['halts'][k]}   lifts {counters['lifts'][k]}")


_FLOOR_COLOURS, _SOC_LEVELS = 192, 56  # a frame's palette: the floor's colours, SoC levels, black, white


def _palette_floor(image: FloorImage) -> tuple[Any, dict[str, int]]:
    """The floor picture in palette mode, with palette entries for the SoC levels and the text: every
    frame shares the one palette, so a frame is drawn, not quantized."""
    from PIL import Image

    with Image.open(io.BytesIO(image.png)) as png:
        base = png.convert("RGB").quantize(colors=_FLOOR_COLOURS, dither=Image.Dither.NONE)
    palette = (base.getpalette() or [])[: 3 * _FLOOR_COLOURS]
    palette += [0] * (3 * _FLOOR_COLOURS - len(palette))
    for colour in soc_colours(np.linspace(0.0, 1.0, _SOC_LEVELS)) + ["#000000", "#ffffff", "#222222"]:
        palette += [int(colour[i:i + 2], 16) for i in (1, 3, 5)]
    base.putpalette(palette)
    first = _FLOOR_COLOURS + _SOC_LEVELS
    return base, {"black": first, "white": first + 1, "outline": first + 2}


def _draw_frames(run: RunResult, image: FloorImage, times: np.ndarray) -> list:
    """One palette image per frame: the floor, the AGVs (SoC colour; a cross when halted), the clock."""
    from PIL import Image, ImageDraw, ImageFont

    pos, col, row = _frames_px(run, image, times)
    counters = counters_at(run, times)
    r = image.marker_px(run.floor)
    font = ImageFont.load_default(size=14)
    base, ink = _palette_floor(image)
    level = np.rint(np.clip(np.nan_to_num(pos.soc), 0.0, 1.0) * (_SOC_LEVELS - 1)).astype(int) + _FLOOR_COLOURS
    bar = 24
    frames = []
    for k, t in enumerate(times):
        frame = Image.new("P", (image.width_px, image.height_px + bar), ink["white"])
        frame.putpalette(base.getpalette())
        frame.paste(base, (0, bar))
        draw = ImageDraw.Draw(frame)
        draw.text((6, 4), _hud(run, counters, k, t), fill=ink["black"], font=font)
        for a in range(len(pos.agv_ids)):
            if not pos.on_floor[a, k]:
                continue
            cx, cy = col[a, k], row[a, k] + bar
            if pos.halted[a, k]:
                draw.line([(cx - r, cy - r), (cx + r, cy + r)], fill=ink["black"], width=3)
                draw.line([(cx - r, cy + r), (cx + r, cy - r)], fill=ink["black"], width=3)
            else:
                draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=int(level[a, k]), outline=ink["outline"])
        frames.append(frame)
    return frames


def write_gif(run: RunResult, path: Path, times: np.ndarray, fps: int = FPS) -> int:
    """An animated GIF of the frames at ``times``; returns the frame count."""
    frames = _draw_frames(run, floor_image(run.floor, dpi=80), times)
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:], duration=int(round(1000 / fps)),
                   loop=0)
    return len(frames)


def write_png(run: RunResult, path: Path, at_s: float) -> int:
    """One frame, at ``at_s``, as a PNG."""
    _draw_frames(run, floor_image(run.floor, dpi=100), np.array([at_s]))[0].save(path, format="PNG")
    return 1


def write_html(run: RunResult, path: Path, times: np.ndarray, fps: int = FPS) -> int:
    """One self-contained HTML page that plays the frames (floor picture and data inline)."""
    image = floor_image(run.floor, dpi=100)
    pos, col, row = _frames_px(run, image, times)
    counters = counters_at(run, times)
    soc_index = np.rint(np.clip(np.nan_to_num(pos.soc), 0.0, 1.0) * 255).astype(int)
    data = {"name": str(run.summary.get("scenario", "run")), "fps": fps, "t": np.round(times, 2).tolist(),
            "ids": pos.agv_ids, "palette": soc_colours(np.linspace(0.0, 1.0, 256)),
            "x": np.round(np.nan_to_num(col.T), 1).tolist(), "y": np.round(np.nan_to_num(row.T), 1).tolist(),
            "c": soc_index.T.tolist(), "on": pos.on_floor.T.astype(int).tolist(),
            "halted": pos.halted.T.astype(int).tolist(), "counters": {k: v.tolist() for k, v in counters.items()}}
    page = _HTML.format(name=_esc(data["name"]), width=image.width_px, height=image.height_px,
                        r=f"{image.marker_px(run.floor):.1f}", png=base64.b64encode(image.png).decode("ascii"),
                        data=json.dumps(data, separators=(",", ":")))
    path.write_text(page, encoding="utf-8")
    return len(times)


def _esc(text: str) -> str:
    import html

    return html.escape(text)


def replay(run_dir: str | Path, out: str | Path | None = None, *, speed: float | None = None,
           from_s: float | None = None, to_s: float | None = None, at_s: float | None = None,
           fps: int = FPS) -> tuple[Path, int]:
    """Write a replay of the run in ``run_dir`` to ``out`` (.gif, .html or .png; default
    RUN_DIR/replay.gif); returns the path and the frame count."""
    run = read_run(run_dir)
    path = Path(out) if out is not None else Path(run_dir) / "replay.gif"
    kind = path.suffix.lower()
    if kind not in (".gif", ".html", ".png"):
        raise ReplayError(f"--out: {path}: write .gif, .html or .png")
    if not is_whole(fps) or not 1 <= fps <= 60:
        raise ReplayError(f"--fps: must be a whole number from 1 to 60, got {fps!r}")
    end_s = float(run.summary.get("sim_time_s") or 0.0)
    if end_s <= 0:
        raise ReplayError(f"{run_dir}: the run lasted no time: nothing to replay")
    if kind == ".png":
        lo, hi = (from_s or 0.0), (end_s if to_s is None else to_s)
        at = (lo + hi) / 2.0 if at_s is None else at_s
        if not (isinstance(at, (int, float)) and math.isfinite(at) and at >= 0):
            raise ReplayError(f"--at: must be a time >= 0 s, got {at!r}")
        return path, write_png(run, path, float(at))
    times = frame_times(end_s, speed, from_s, to_s, fps)
    writer = write_gif if kind == ".gif" else write_html
    return path, writer(run, path, times, fps)


_HTML = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>agvfleet replay: {name}</title>
<style>
body {{ font-family: sans-serif; margin: 12px; }}
#stage {{ position: relative; max-width: {width}px; }}
#stage img {{ width: 100%; display: block; }}
#stage svg {{ position: absolute; left: 0; top: 0; width: 100%; height: 100%; }}
#hud {{ font: 14px monospace; margin: 6px 0; }}
.controls {{ margin: 6px 0; }}
</style></head>
<body>
<div id="hud"><b>{name}</b> t = <span id="clock">0</span> s &middot; done <span id="done">0</span>
&middot; open <span id="open">0</span> &middot; halts <span id="halts">0</span> &middot; lifts <span id="lifts">0</span></div>
<div class="controls"><button id="play">pause</button>
<input id="frame" type="range" min="0" value="0" style="width:50%">
<select id="speed"><option value="0.5">0.5x</option><option value="1" selected>1x</option>
<option value="2">2x</option><option value="4">4x</option></select> <span id="frameno"></span></div>
<div id="stage"><img alt="floor" src="data:image/png;base64,{png}">
<svg id="fleet" viewBox="0 0 {width} {height}"></svg></div>
<p style="font-size:12px;color:#555">Colour: the AGV's state of charge (red empty, green full); a cross: halted.
Made by <code>agvfleet replay</code> from the run's own files.</p>
<script>
const D = {data};
const R = {r};
const svg = document.getElementById("fleet");
const NS = "http://www.w3.org/2000/svg";
const marks = D.ids.map(id => {{
  const g = document.createElementNS(NS, "g"); g.setAttribute("class", "agv"); g.dataset.agv = id;
  const c = document.createElementNS(NS, "circle"); c.setAttribute("r", R); c.setAttribute("stroke", "#222");
  const t = document.createElementNS(NS, "title"); t.textContent = id; c.appendChild(t);
  const x = document.createElementNS(NS, "path"); x.setAttribute("stroke", "#000"); x.setAttribute("stroke-width", 3);
  x.setAttribute("d", `M${{-R}},${{-R}}L${{R}},${{R}}M${{-R}},${{R}}L${{R}},${{-R}}`);
  g.appendChild(c); g.appendChild(x); svg.appendChild(g); return {{g, c, x}};
}});
const slider = document.getElementById("frame"); slider.max = D.t.length - 1;
let k = 0, playing = true, last = null;
function show(i) {{
  k = i; slider.value = i;
  document.getElementById("clock").textContent = D.t[i].toFixed(1);
  for (const n of ["done", "open", "halts", "lifts"]) document.getElementById(n).textContent = D.counters[n][i];
  document.getElementById("frameno").textContent = `frame ${{i + 1}} of ${{D.t.length}}`;
  marks.forEach((m, a) => {{
    m.g.style.display = D.on[i][a] ? "" : "none";
    m.g.setAttribute("transform", `translate(${{D.x[i][a]}},${{D.y[i][a]}})`);
    m.c.setAttribute("fill", D.palette[D.c[i][a]]);
    m.c.style.display = D.halted[i][a] ? "none" : ""; m.x.style.display = D.halted[i][a] ? "" : "none";
  }});
}}
function tick(now) {{
  if (playing) {{
    const speed = parseFloat(document.getElementById("speed").value);
    if (last === null || now - last >= 1000 / (D.fps * speed)) {{ last = now; show((k + 1) % D.t.length); }}
  }}
  requestAnimationFrame(tick);
}}
document.getElementById("play").onclick = e => {{ playing = !playing; e.target.textContent = playing ? "pause" : "play"; }};
slider.oninput = () => show(parseInt(slider.value));
show(0); requestAnimationFrame(tick);
</script>
</body></html>
"""
