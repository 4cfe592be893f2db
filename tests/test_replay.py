"""A run's pictures from its own files: timeline.png, and the replay (GIF, HTML, one PNG frame)."""

from __future__ import annotations

import io
import json
import re

import numpy as np
import pandas as pd
import pytest
from PIL import Image, ImageSequence

from agvfleet.cli import main
from agvfleet.drawing import floor_image
from agvfleet.replay import frame_times, positions_at, read_run, tracks
from agvfleet.model import FleetModel, run_scenario
from agvfleet.scenario import load_builtin
from agvfleet.timeline import lanes, marks, state_spans, timeline_png

SCENARIO = "grid-small"  # a built-in: 8 AGVs on a 6 x 6 grid, random tasks


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """The built-in run (900 s), written as ``agvfleet run`` writes it; (folder, result)."""
    folder = tmp_path_factory.mktemp("viz") / "run"
    return folder, run_scenario(load_builtin(SCENARIO), folder, until_s=900.0)


@pytest.fixture(scope="module")
def run_dir(ran):
    return ran[0]


def test_a_run_writes_its_floor_and_a_timeline_with_a_lane_per_agv(ran):
    run_dir, result = ran
    for name in ("floor.json", "floor.png", "timeline.png"):
        assert (run_dir / name).is_file(), name
    run = read_run(run_dir)
    assert set(run.floor.graph.nodes) == {f"J{r}_{c}" for r in range(6) for c in range(6)}
    png = (run_dir / "timeline.png").read_bytes()
    assert png == timeline_png(result)  # the same run gives the same bytes
    assert timeline_png(run) == timeline_png(run) and timeline_png(run)[:4] == b"\x89PNG"  # also from its files
    with Image.open(io.BytesIO(png)) as image:
        width, height = image.size
    assert width > 800 and 250 < height < 800  # 8 lanes
    spans = state_spans(run.traversals, run.tasks, run.events, run.summary["sim_time_s"])
    assert {"driving empty", "driving loaded", "loading", "unloading"} <= set(spans.state)
    assert set(spans.agv_id) <= set(run.summary["agvs"])
    drive = run.traversals.end_s - run.traversals.observed_s
    driving = spans[spans.state.str.startswith("driving")]
    assert len(driving) == len(run.traversals) and np.allclose(np.sort(driving.start_s), np.sort(drive))


def test_a_large_fleet_gets_an_even_sample_of_lanes():
    ids = [f"AGV{i}" for i in range(1, 121)]
    shown = lanes(ids)
    assert len(shown) == 50 and shown[0] == "AGV1" and shown[-1] == "AGV120"
    assert lanes(ids[:7]) == ids[:7]


def test_positions_follow_the_traversal_records(run_dir):
    run = read_run(run_dir)
    track = tracks(run)
    nodes = run.floor.graph.nodes
    rows = run.traversals[run.traversals.completed & (run.traversals.wait_s > 0.5)].head(5)
    assert len(rows) > 0
    for row in rows.to_dict("records"):
        k = track.agv_ids.index(row["agv_id"])
        drive_s = row["end_s"] - row["observed_s"]
        times = [row["start_s"] + 0.25 * row["wait_s"], drive_s + 0.5 * row["observed_s"], row["end_s"]]
        pos = positions_at(track, times)
        u, v = nodes[row["from"]], nodes[row["to"]]
        assert (pos.x[k, 0], pos.y[k, 0]) == pytest.approx((u["x"], u["y"]))  # waiting at the tail
        assert (pos.x[k, 1], pos.y[k, 1]) == pytest.approx(((u["x"] + v["x"]) / 2, (u["y"] + v["y"]) / 2))
        assert (pos.x[k, 2], pos.y[k, 2]) == pytest.approx((v["x"], v["y"]))  # at the head on arrival
        assert pos.soc[k, 1] == pytest.approx((row["soc_start"] + row["soc_end"]) / 2)
    start = positions_at(track, [0.0])
    for k, agv in enumerate(track.agv_ids):
        node = nodes[run.summary["agvs"][agv]["start_node"]]
        assert (start.x[k, 0], start.y[k, 0]) == (node["x"], node["y"])


def test_a_gif_has_the_frames_asked_for_and_a_frame_shows_the_agvs_where_the_records_put_them(run_dir, tmp_path):
    out = tmp_path / "replay.gif"
    assert main(["replay", str(run_dir), "--out", str(out), "--speed", "60", "--from", "100", "--to", "400"]) == 0
    expected = frame_times(900.0, speed=60, from_s=100, to_s=400)
    assert len(expected) == 51
    with Image.open(out) as gif:
        frames = [f.convert("RGB") for f in ImageSequence.Iterator(gif)]
    image = floor_image(read_run(run_dir).floor, dpi=80)
    assert len(frames) == 51 and frames[0].size == (image.width_px, image.height_px + 24)
    # frame 25 (t = 350 s): every AGV on the floor is a disc of its SoC colour where positions_at puts it
    run = read_run(run_dir)
    pos = positions_at(tracks(run), [expected[25]])
    col, row = image.to_px(pos.x[:, 0], pos.y[:, 0])
    pixels = frames[25].load()
    for a in range(len(pos.agv_ids)):
        r, g, b = pixels[int(round(col[a])), int(round(row[a])) + 24]
        assert not (r > 200 and g > 200 and b > 200), pos.agv_ids[a]  # not the white floor: a marker is there


def test_the_html_replay_is_self_contained_and_holds_every_frame(run_dir, tmp_path):
    out = tmp_path / "replay.html"
    assert main(["replay", str(run_dir), "--out", str(out), "--speed", "30"]) == 0
    text = out.read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//|url\(\s*["']?(https?:)?//|@import""", text)
    data = json.loads(re.search(r"const D = (\{.*?\});\n", text).group(1))
    assert len(data["t"]) == len(frame_times(900.0, speed=30)) == len(data["x"]) == 301
    assert data["ids"] == sorted(read_run(run_dir).summary["agvs"], key=lambda s: int(s[3:]))


def test_one_frame_as_png(run_dir, tmp_path):
    out = tmp_path / "frame.png"
    assert main(["replay", str(run_dir), "--out", str(out), "--at", "450"]) == 0
    with Image.open(out) as image:
        assert image.format == "PNG" and image.size[0] > 300


@pytest.mark.parametrize("args, message", [
    (["--speed", "0"], "--speed: must be a number > 0"),
    (["--speed", "nan"], "expected a finite number"),
    (["--speed", "0.001"], "frames (at most 3000)"),
    (["--from", "500", "--to", "100"], "--from/--to: need 0 <= from < to"),
    (["--out", "x.mp4"], "write .gif, .html or .png"),
    (["--fps", "0"], "--fps: must be a whole number from 1 to 60"),
])
def test_bad_replay_input_is_one_line_and_exit_2(run_dir, tmp_path, capsys, args, message):
    if "--out" not in args:
        args = args + ["--out", str(tmp_path / "r.gif")]
    assert main(["replay", str(run_dir), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err


def test_a_folder_that_is_not_a_run_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "none")]) == 2
    assert "not a folder" in capsys.readouterr().err
    (tmp_path / "summary.json").write_text("{}")
    assert main(["replay", str(tmp_path)]) == 2
    assert "not a run folder: no floor.json, traversals.csv, tasks.csv, events.csv" in capsys.readouterr().err
    for name in ("floor.json", "traversals.csv", "tasks.csv", "events.csv"):
        (tmp_path / name).write_text("garbage\n")
    assert main(["replay", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot read the run" in err


def test_traversals_without_a_wait_start_driving_at_once():
    from agvfleet.floor import ShopFloor
    from agvfleet.records import RunResult

    floor = ShopFloor.builtin("grid:1x3")
    trav = pd.DataFrame({"start_s": [2.0], "end_s": [6.0], "agv_id": ["A"], "from": ["J0_0"], "to": ["J0_1"],
                         "observed_s": [4.0], "soc_start": [0.8], "soc_end": [0.7], "wait_s": [0.0],
                         "completed": [False], "task_id": [""]})
    empty = pd.DataFrame({"time_s": [], "kind": [], "agv_id": [], "detail": []})
    run = RunResult({"agvs": {"A": {"start_node": "J0_0", "start_soc": 0.8}}, "sim_time_s": 10.0},
                    pd.DataFrame(), pd.DataFrame(), trav, empty, floor=floor)
    pos = positions_at(tracks(run), [0.0, 4.0, 6.0, 9.0])
    assert pos.x[0].tolist() == [0.0, 12.5, 25.0, 25.0]  # a drive the battery did not finish ends half-way


def test_a_breakdown_is_a_broken_span_and_a_mark_on_its_lane():
    result = FleetModel(load_builtin("disruption")).run(progress=False)
    events = result.events
    down = events[events.kind == "breakdown"].iloc[0]
    up = events[(events.kind == "repaired") & (events.agv_id == down.agv_id)].iloc[0]
    spans = state_spans(result.traversals, result.tasks, events, result.summary["sim_time_s"])
    broken = spans[spans.state == "broken"]
    assert list(zip(broken.agv_id, broken.start_s, broken.end_s)) == [(down.agv_id, down.time_s, up.time_s)]
    m = marks(events, result.assignments)
    assert ((m.kind == "breakdown") & (m.agv_id == down.agv_id) & (m.time_s == down.time_s)).sum() == 1
    assert timeline_png(result)[:4] == b"\x89PNG"
