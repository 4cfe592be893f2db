"""Admission control (``coordinator.admission``): the cap on AGVs at work where more of them jam."""

from __future__ import annotations

import math
from collections import Counter

import pandas as pd
import pytest

from builders import parsed, run
from fleet_checks import assert_invariants
from test_joint import FLOORS
from agvfleet.model import FleetModel
from agvfleet.traffic.admission import CALM_S, DECREASE, HOLD_S, JAM_SHARE, Admission, PortCaps


def test_recurring_jams_cut_the_cap_at_most_once_per_hold_and_calm_raises_it_one_at_a_time():
    cap = Admission(fleet_size=12)
    assert cap.look(0.0, jammed=0, at_work=12) is None and cap.cap == 12  # never above the fleet
    assert cap.look(10.0, jammed=2, at_work=12) is None and cap.cap == 12  # one jam: no cut
    assert cap.look(30.0, jammed=2, at_work=12) == "cut" and cap.cap == int(DECREASE * 12)
    assert cap.look(30.0 + HOLD_S / 2, jammed=1, at_work=9) is None and cap.cap == 9  # held
    assert cap.look(30.0 + HOLD_S, jammed=1, at_work=9) == "cut" and cap.cap == int(DECREASE * 9)
    jam_s = 30.0 + HOLD_S
    assert cap.look(jam_s + CALM_S - 1.0, jammed=0, at_work=6) is None  # not calm long enough
    assert cap.look(jam_s + CALM_S, jammed=0, at_work=6) == "raised" and cap.cap == 7
    assert cap.look(jam_s + 2 * CALM_S, jammed=0, at_work=6) == "raised" and cap.cap == 8
    assert cap.room(at_work=6) == 2 and cap.room(at_work=9) == 0
    for k in range(40):  # jams with few at work never cut it below one AGV
        cap.look(1e4 + k * HOLD_S / 2, jammed=1, at_work=1)
    assert cap.cap == 1 and cap.room(at_work=0) == 1
    assert (cap.cuts, cap.raises) == (3, 2)
    assert cap.lift() == "raised" and cap.cap == 12 and cap.room(at_work=9) == 3  # the guarantee is back
    assert cap.lift() is None and cap.raises == 3


def test_one_jammed_agv_among_many_at_work_is_no_jam():
    cap = Admission(fleet_size=60)
    few = math.ceil(JAM_SHARE * 60) - 1
    for t in (0.0, 30.0, 60.0, 90.0):
        assert cap.look(t, jammed=few, at_work=60) is None
    assert cap.cap == 60
    assert cap.look(120.0, jammed=few + 1, at_work=60) is None  # (the first look that finds a jam)
    assert cap.look(150.0, jammed=few + 1, at_work=60) == "cut" and cap.cap == 45


def _busy(floor: str, agvs: int, seed: int, admission: str, until_s: float = 3600.0, batch: bool = False,
          port_cap: str = "auto"):
    data = {"name": f"{floor}-{seed}", "seed": seed, "until": until_s,
            "floor": {"file": str(FLOORS / f"{floor}.building.yaml")}, "fleet": {"count": agvs, "soc": [0.6, 1.0]},
            "tasks": {"generator": {"rate_per_hour": 10.0 * agvs, "until": until_s}},
            "coordinator": {"policy": "estimated", "charge_below": 0.2, "admission": admission,
                            "batch": batch, "port_cap": port_cap}}
    return run(parsed(data, f"<{floor}>"))


def _watch_assignments(monkeypatch) -> list:
    """The (time, task) of every new unpinned task given while the cap's worth of AGVs are at work."""
    from agvfleet.coordinator import Coordinator
    from agvfleet.domain import AssignKind

    given_over_cap = []
    assign = Coordinator.assign

    def checked(self, task, agv, decision, kind, previous):
        cap = self.model.traffic_rule.admission
        if cap is not None and kind == AssignKind.ASSIGN and task.pinned_agv is None and len(self.assigned) >= cap.cap:
            given_over_cap.append((self.model.env.now, task.task_id))
        return assign(self, task, agv, decision, kind, previous)

    monkeypatch.setattr(Coordinator, "assign", checked)
    return given_over_cap


def test_a_tree_map_with_too_many_agvs_serves_more_tasks_with_fewer_at_work(monkeypatch):
    """Twelve busy AGVs on the 21-node battle_royale map (an hour, seeds 1-8, the cap per port
    off; 77 tasks and 41 lifts without the cap, 82 and 17 with it): with the cap the
    fleet serves more tasks with fewer lifts; no new task goes to an AGV while the cap's worth
    of AGVs are at work; every task still ends completed, failed with a reason, or open."""
    given_over_cap = _watch_assignments(monkeypatch)
    done = {"auto": 0, "none": 0}
    lifts = dict(done)
    for seed in range(1, 9):
        for mode in done:
            model, result = _busy("battle_royale", 12, seed, mode, port_cap="none")
            assert_invariants(model, result)
            done[mode] += result.summary["tasks"]["completed"]
            lifts[mode] += result.summary["lifts"]
            cap = model.traffic_rule.admission
            changes = result.events[result.events.kind == "admission"]
            if mode == "none":
                assert cap is None and changes.empty
            else:
                assert cap.cuts > 0 and len(changes) == cap.cuts + cap.raises
    assert not given_over_cap
    assert done["auto"] > done["none"] and lifts["auto"] < lifts["none"], (done, lifts)


@pytest.mark.parametrize("batch", [False, True])
def test_a_cap_of_one_gives_two_tasks_released_together_one_after_the_other(batch):
    """Two idle AGVs, two tasks released together on a small tree (``test_coordinator``'s
    ``simultaneous`` floor), the cap at one AGV: one by one and in a batch, the second task is
    given only once the first is done; both are completed."""
    from test_coordinator import simultaneous

    model = FleetModel(simultaneous(batch))
    watchdog = model.traffic_rule.watchdog
    assert not watchdog.guaranteed
    watchdog.admission = Admission(fleet_size=2)
    watchdog.admission.cap = 1
    result = model.run(progress=False)
    assert (result.tasks.status == "completed").all()
    first, second = sorted(result.assignments[result.assignments.kind == "assign"].time_s)
    done = result.tasks.dropoff_s.min()
    assert first == pytest.approx(5.0) and second >= done - 1e-9
    assert_invariants(model, result)


@pytest.mark.parametrize("layout", ["grid:5x5", "grid:4x7"])
def test_no_cap_where_the_floor_has_the_guarantee(layout):
    data = {"name": "g", "seed": 2, "until": 1800, "floor": {"layout": layout},
            "fleet": {"count": 6}, "tasks": {"generator": {"rate_per_hour": 300, "until": 1800}},
            "coordinator": {"policy": "estimated"}}
    model, result = run(parsed(data, "<g>"))
    assert model.traffic_rule.admission is None
    assert (result.events.kind == "admission").sum() == 0


# ------------------------------------------------------------------ the cap per port
def _lane_port_floor() -> dict:
    """A 4 x 4 lattice (ports at three corners) with a one-node-wide lane of three nodes off its
    corner G03 to the port X at its dead end."""
    nodes, arcs = [], []
    for r in range(4):
        for c in range(4):
            kind = "port" if (r, c) in ((0, 0), (3, 0), (3, 3)) else "junction"
            nodes.append({"id": f"G{r}{c}", "x": 50 * c, "y": 50 * r, "kind": kind})
            arcs += [{"from": f"G{r}{c - 1}", "to": f"G{r}{c}"}] if c else []
            arcs += [{"from": f"G{r - 1}{c}", "to": f"G{r}{c}"}] if r else []
    lane = ["G03", "L1", "L2", "L3", "X"]
    nodes += [{"id": n, "x": 150 + 50 * k, "y": 0, "kind": "port" if n == "X" else "junction"}
              for k, n in enumerate(lane[1:], start=1)]
    arcs += [{"from": a, "to": b} for a, b in zip(lane, lane[1:])]
    return {"nodes": nodes, "arcs": arcs}


def _to_and_from_x(seed: int, port_cap) -> dict:
    """Eight AGVs, 40 tasks every 10 s, every one loading or unloading at X."""
    tasks = []
    for i in range(40):
        other = ("G00", "G30", "G33")[i % 3]
        pickup, dropoff = ("X", other) if i % 2 == 0 else (other, "X")
        tasks.append({"id": f"T{i}", "pickup": pickup, "dropoff": dropoff, "release": 10.0 * i})
    return {"name": "lane-port", "seed": seed, "until": 3600, "floor": _lane_port_floor(), "fleet": {"count": 8},
            "tasks": tasks, "coordinator": {"policy": "euclidean", "port_cap": port_cap}}


def _held_at(tasks, port: str, task_id: str, t: float) -> int:
    """Tasks other than ``task_id`` that hold ``port`` at ``t``: given before, and not loaded yet
    there or not unloaded yet there."""
    given = (tasks.assigned_s <= t) & (tasks.task_id != task_id)
    to_load = (tasks.pickup == port) & ~(tasks.pickup_s <= t)
    to_unload = (tasks.dropoff == port) & ~(tasks.dropoff_s <= t)
    return int((given & (to_load | to_unload)).sum())


def test_a_port_at_the_end_of_a_lane_takes_one_task_at_a_time_and_no_crowd():
    # X is at a dead end: under auto its cap is 1 and a task holds it from when it is given, to
    # load or to unload there: no task at X is given while another holds it. Without the cap AGVs
    # crowd into the lane: the watchdog steps in 32-37 times an hour, and the mean lead time is
    # 465-944 s against 168-173 s
    lifts, helped, lead = {}, {}, {}
    for port_cap in ("auto", "none"):
        for seed in (1, 2, 3):
            data = _to_and_from_x(seed, port_cap)
            model, res = run(parsed(data, "<lane-port>"))
            assert_invariants(model, res)
            assert (res.tasks.status == "completed").all()
            lifts[port_cap, seed] = res.summary["lifts"]
            helped[port_cap, seed] = int((res.events.kind == "watchdog").sum())
            lead[port_cap, seed] = res.summary["mean_lead_time_s"]
            if port_cap == "auto":
                assert model.coordinator.port_caps.limits()["X"] == 1
                assert model.coordinator.port_caps.dead_ends == {"X"}
                ends = pd.DataFrame(data["tasks"])[["id", "pickup", "dropoff"]].rename(columns={"id": "task_id"})
                tasks = res.tasks.merge(ends, on="task_id")
                at_x = tasks[(tasks.pickup == "X") | (tasks.dropoff == "X")]
                assert len(at_x) == 40
                for task_id, t in zip(at_x.task_id, at_x.assigned_s):
                    assert _held_at(tasks, "X", task_id, t) == 0, (seed, task_id, t)
            else:
                assert model.coordinator.port_caps.limits() is None
    for s in (1, 2, 3):
        assert lifts["auto", s] == helped["auto", s] == 0 < helped["none", s]
        assert lead["auto", s] < 0.5 * lead["none", s]


@pytest.mark.parametrize("port_cap, traffic, layout, expect", [
    ("auto", "pibt", "grid:4x4", 7), ("auto", "reserve", "grid:4x4", None), ("always", "reserve", "grid:4x4", 7),
    (3, "pibt", "grid:4x4", 3), ("none", "pibt", "paper-map", None)])
def test_port_caps_by_mode(port_cap, traffic, layout, expect):
    # auto caps every port under pibt, at its room (a grid:4x4 border port: 7 nodes within two
    # arcs), and none under reserve; always caps them under either; a number caps every port
    model = FleetModel(parsed({"name": "caps", "floor": {"layout": layout}, "fleet": {"count": 2}, "tasks": [],
                               "coordinator": {"port_cap": port_cap, "traffic": traffic}}, "<caps>"))
    limits = model.coordinator.port_caps.limits()
    if expect is None:
        assert limits is None
    else:
        assert set(limits) == set(model.floor.ports) and limits["J0_2"] == expect


def test_port_caps_are_cut_on_jams_there_and_raised_when_calm():
    from collections import Counter

    caps = PortCaps({"X": 6, "Y": 4})
    assert caps.look(0.0, Counter({"X": 1}), Counter({"X": 6})) == []  # one jam: no cut
    assert caps.look(30.0, Counter({"X": 2}), Counter({"X": 6})) == [("X", "cut")] and caps.cap == {"X": 4, "Y": 4}
    assert caps.look(60.0, Counter({"X": 1}), Counter({"X": 4})) == []  # at most once per HOLD_S
    assert caps.look(30.0 + HOLD_S, Counter({"X": 1}), Counter({"X": 4})) == [("X", "cut")] and caps.cap["X"] == 3
    assert caps.look(30.0 + HOLD_S + CALM_S, Counter(), Counter()) == [("X", "raised")] and caps.cap["X"] == 4
    for k in range(2, 4):
        caps.look(30.0 + HOLD_S + k * CALM_S, Counter(), Counter())
    assert caps.cap["X"] == 6 and caps.look(1e4, Counter(), Counter()) == []  # never above its room
    assert caps.look(2e4, Counter({"Z": 3}), Counter({"Z": 3})) == []  # not a port: nothing to cap


def test_the_kept_count_of_ports_bound_for_matches_a_fresh_count_after_every_change():
    # c.assigned keeps bound_for of its tasks as tasks are given, loaded, taken over, returned and
    # end: a dispatch reads it instead of counting every given task (1,000 at warehouse scale)
    import copy
    import pickle

    from agvfleet.domain import Task
    from agvfleet.traffic.admission import AssignedTasks, bound_for

    dead = frozenset({"X"})
    t1, t2, t3 = Task("T1", "A", "X", 0.0), Task("T2", "X", "B", 0.0), Task("T3", "B", "A", 0.0)
    given = AssignedTasks()
    given["AGV1"] = t1  # given before the count starts: counted when it does
    bound = given.count_ports(dead)
    assert bound == bound_for([t1], dead) and given.count_ports(dead) is bound
    given["AGV2"] = t2
    given["AGV3"] = t1  # (an entry overwritten: the old task is counted out)
    given["AGV3"] = t3
    with pytest.raises(ValueError, match="dead_ends changed"):
        given.count_ports(frozenset())
    given.loaded(t1, 5.0)
    assert t1.pickup_s == 5.0 and +bound == bound_for(given.values(), dead) == {"X": 2, "B": 1}
    twin = pickle.loads(pickle.dumps(given))  # (a copy keeps its items and its count)
    ids = lambda tasks: {agv: t.task_id for agv, t in tasks.items()}  # noqa: E731
    double = copy.copy(given)
    assert ids(twin) == ids(given) == ids(double) and twin.bound == double.bound == bound
    assert +twin.unloading == +double.unloading == +given.unloading == Counter(t.dropoff for t in given.values())
    assert double.bound is not bound and +bound == bound_for(given.values(), dead)  # (the original's count untouched)
    del given["AGV3"]  # taken over: the same task to another AGV
    given["AGV4"] = t3
    assert given.pop("AGV2") is t2 and given.pop("AGV9", None) is None
    assert +bound == bound_for(given.values(), dead) == {"X": 1, "B": 1}
    given.pop("AGV1"), given.pop("AGV4")
    assert not +bound and min(bound.values()) == 0
    for change in (lambda: given.update({"AGV1": t1}), lambda: given.setdefault("AGV1", t1), given.clear,
                   given.popitem):
        with pytest.raises(TypeError):
            change()


@pytest.mark.parametrize("seed", [1, 2])
def test_every_dispatch_reads_the_same_ports_bound_for_as_a_fresh_count(monkeypatch, seed):
    # a run with a dead-end port held from when its task is given, port caps and re-assignments
    # (1 and 2 in these seeds): at every read of the kept count it equals bound_for over the given tasks
    from agvfleet import dispatch
    from agvfleet.traffic.admission import bound_for

    looks = []
    port_bound = dispatch.Dispatcher._port_bound

    def checked(self):
        limits, bound = port_bound(self)
        if bound is not None:
            fresh = bound_for(self.c.assigned.values(), self.c.port_caps.dead_ends, self.c.port_caps.zones)
            unloading = Counter(t.dropoff for t in self.c.assigned.values())
            looks.append(+bound == fresh and min(bound.values(), default=0) >= 0
                         and +self.c.assigned.unloading == unloading)
        return limits, bound

    monkeypatch.setattr(dispatch.Dispatcher, "_port_bound", checked)
    model, res = run(parsed(_to_and_from_x(seed, "auto"), "<lane-port>"))
    assert_invariants(model, res)
    assert len(looks) > 20 and all(looks)


@pytest.mark.parametrize("seed", [1, 2])
def test_every_dispatch_walks_the_queue_only_as_far_as_its_last_task_at_an_open_port(monkeypatch, seed):
    # under port caps a dispatch looks only at tasks whose pickup may take one more AGV, and ends
    # its walk past the last of them, counted by the queue (PendingTasks.at_pickup): at every
    # dispatch that count equals a fresh one, and the tasks it gives are among those
    from agvfleet import dispatch

    looks = []
    each = dispatch.Dispatcher.each

    def checked(self, pending, room):
        limits, bound = self._port_bound()
        open_ports = {p for p, cap in limits.items() if bound[p] < cap}
        at_open = [t for t in pending if t.pickup in open_ports]
        counted = pending.waiting_at(open_ports)
        gone = each(self, pending, room)
        looks.append((counted == len(at_open), len(at_open), len(pending), gone <= set(at_open)))
        return gone

    monkeypatch.setattr(dispatch.Dispatcher, "each", checked)
    model, res = run(parsed(_to_and_from_x(seed, "auto"), "<lane-port>"))
    assert_invariants(model, res)
    assert len(looks) > 20 and all(same and inside for same, _, _, inside in looks)
    assert any(0 < n_open < n for _, n_open, n, _ in looks)  # (tasks waiting at a full port, and some not)


def _wing_floor() -> dict:
    """A loop of four (ports A, C) and, behind its node D, a single-track wing D - E - F - G with
    ports F and G (G at its end): one zone behind D and one behind E, each with one dead end."""
    def node(i, x, y, kind="junction"):
        return {"id": i, "x": x, "y": y, "kind": kind}
    nodes = [node("A", 0, 0, "port"), node("B", 300, 0), node("C", 300, 300, "port"), node("D", 0, 300),
             node("E", 0, 600), node("F", 0, 900, "port"), node("G", 0, 1200, "port")]
    arcs = [{"from": u, "to": v} for u, v in (("A", "B"), ("B", "C"), ("C", "D"), ("D", "A"), ("D", "E"), ("E", "F"), ("F", "G"))]
    return {"nodes": nodes, "arcs": arcs}


def test_dead_end_zones_of_a_wing_and_their_caps():
    from agvfleet.floor import ShopFloor
    from agvfleet.traffic.admission import dead_end_zones
    floor = parsed({"name": "wing", "floor": _wing_floor(), "fleet": {"count": 1}}).floor
    zones = dead_end_zones(floor.graph, floor.ports, floor.chargers)
    # behind D and, inside it, behind E: the same two ports and the same cap, so only D's is kept
    assert zones.of == {"F": (("zone", "D"),), "G": (("zone", "D"),)}
    assert zones.cap == {("zone", "D"): 1}  # (G, the wing's one dead end)
    assert zones.nodes[("zone", "D")] == frozenset("EFG")
    charged = dead_end_zones(floor.graph, ["A", "C", "F"], ["G"])  # a port and a charger: a zone too
    assert charged.of == {"F": (("zone", "D"),)}
    lone = dead_end_zones(floor.graph, ["A", "C", "F"])  # one destination: its port's rule does it
    assert not lone.of
    grid = ShopFloor.builtin("grid:4x4")  # biconnected: no zone
    assert not dead_end_zones(grid.graph, grid.ports, grid.chargers).of


@pytest.mark.parametrize("seed", [1, 2])
def test_a_single_track_wing_takes_one_task_at_a_time_and_frees_it_once_its_agv_is_out(monkeypatch, seed):
    """Tasks between the loop's ports and the wing's: at every dispatch the kept count of each
    zone equals a fresh one and stays within its cap; a loaded AGV frees its pickup's zones on
    leaving them (before it unloads); every task is done, with no lift."""
    from agvfleet import coordinator, dispatch
    from agvfleet.traffic.admission import bound_for

    tasks = [{"id": f"T{i}", "pickup": ("F", "G", "A", "C")[i % 4], "dropoff": ("A", "C", "G", "F")[i % 4],
              "release": 15.0 * i} for i in range(16)]
    data = {"name": "wing", "seed": seed, "until": 7200, "floor": _wing_floor(), "fleet": {"count": 3},
            "tasks": tasks, "coordinator": {"policy": "euclidean", "port_cap": "always"}}
    looks, freed = [], []
    port_bound = dispatch.Dispatcher._port_bound

    def checked(self):
        limits, bound = port_bound(self)
        gate = self.c.port_caps
        fresh = bound_for(self.c.assigned.values(), gate.dead_ends, gate.zones)
        looks.append(+bound == fresh and all(bound[k] <= cap for k, cap in gate.zones.cap.items()))
        return limits, bound

    moved = coordinator.Coordinator._traversed

    def traversed(self, r):
        task = self.assigned.get(r.agv_id)
        before = task.zones_to_leave if task is not None else ()
        out = moved(self, r)
        if before and not task.zones_to_leave and task.dropoff_s is None:
            freed.append(task.task_id)
        return out

    monkeypatch.setattr(dispatch.Dispatcher, "_port_bound", checked)
    monkeypatch.setattr(coordinator.Coordinator, "_traversed", traversed)
    model, res = run(parsed(data))
    assert_invariants(model, res)
    assert len(looks) > 10 and all(looks)
    assert set(res.tasks.status) == {"completed"} and res.summary["lifts"] == 0
    assert freed  # a task from F or G freed the wing on its way out, before its dropoff


def _fork_floor() -> dict:
    """A loop of four (ports A, C) and, behind its node D, a fork D - E with three one-node rooms
    F, G, H off E, each a port: one zone behind D, of E and the rooms, whose cap is 3."""
    nodes = [{"id": i, "x": x, "y": y, "kind": kind} for i, x, y, kind in (
        ("A", 0, 0, "port"), ("B", 300, 0, "junction"), ("C", 300, 300, "port"), ("D", 0, 300, "junction"),
        ("E", 0, 600, "junction"), ("F", -300, 600, "port"), ("G", 0, 900, "port"), ("H", 300, 600, "port"))]
    arcs = [{"from": u, "to": v} for u, v in (("A", "B"), ("B", "C"), ("C", "D"), ("D", "A"), ("D", "E"),
                                               ("E", "F"), ("E", "G"), ("E", "H"))]
    return {"nodes": nodes, "arcs": arcs}


@pytest.mark.parametrize("standing, cut", [(("E", "F"), True), (("A", "B"), False)])
def test_a_zones_cap_is_cut_only_by_jams_of_agvs_inside_it(standing, cut):
    """Three tasks into the fork's zone; two of their AGVs due a joint plan on two looks in
    ``HOLD_S``: standing in the zone they cut its cap to ``DECREASE`` of the tasks holding it
    (recorded at its entrance) -- a head-on meeting in its single-track corridors --, standing
    outside it (queued on the loop, say) they do not; calm raises it back by one to its room."""
    from agvfleet.domain import Task

    model = FleetModel(parsed({"name": "fork", "floor": _fork_floor(), "fleet": {"count": 3},
                               "coordinator": {"port_cap": "always"}}))
    c = model.coordinator
    gate = c.port_caps
    zone = ("zone", "D")
    assert gate.limits()[zone] == 3 and gate.zones.nodes[zone] == frozenset("EFGH")
    for k, room in enumerate("FGH", start=1):
        c.assigned[f"AGV{k}"] = Task(f"T{k}", room, "A", 0.0)
    inside = [("AGV1", standing[0]), ("AGV2", standing[1])]
    for now in (0.0, 30.0):
        gate.jams(now, ["F", "G"], inside)
    assert gate.limits()[zone] == (math.floor(DECREASE * 3) if cut else 3)
    events = model.records.events
    assert [(e.kind, e.node) for e in events] == ([("port_cap", "D")] if cut else [])
    if cut:
        assert "at most 2 tasks holding the dead-end zone behind it (3 now)" in events[0].detail
        gate.jams(30.0 + CALM_S, [], [])
        assert gate.limits()[zone] == 3 and events[-1].detail.startswith("raised: at most 3 tasks")


def test_a_jammed_port_holds_its_dropoffs_until_calm():
    """Loaded AGVs converge on a dropoff whatever its cap (which holds tasks back by their
    pickup): once the watchdog finds AGVs bound for a port jammed, a task to unload there waits
    while as many tasks as the port's cap are given to unload there; others go on; after
    ``CALM_S`` without a jam there it is given again. The count of tasks to unload per port
    follows every change of the given tasks."""
    from agvfleet.domain import Task
    from agvfleet.traffic.admission import bound_for

    model = FleetModel(parsed({"name": "fork", "floor": _fork_floor(), "fleet": {"count": 8},
                               "coordinator": {"port_cap": "always"}}))
    c = model.coordinator
    gate = c.port_caps
    cap = gate.limits()["A"]
    assert "A" not in gate.dead_ends and 1 < cap < 7
    for k in range(1, cap + 1):  # cap tasks from C to unload at A, loaded: bound for A
        c.assigned[f"AGV{k}"] = task = Task(f"T{k}", "C", "A", 0.0)
        c.assigned.loaded(task, 1.0)
    to_a, to_g = Task("N1", "C", "A", 0.0), Task("N2", "C", "G", 0.0)
    assert c.dispatcher.givable([to_a, to_g]) == [to_a, to_g]  # no jam: the dropoff is not held
    gate.jams(0.0, ["A"], [])
    assert gate.holding == {"A"} and c.dispatcher.givable([to_a, to_g]) == [to_g]
    c.assigned.pop("AGV1")  # one fewer to unload at A: room for one more
    assert c.assigned.unloading["A"] == cap - 1 and c.dispatcher.givable([to_a]) == [to_a]
    c.assigned["AGV1"] = Task("T1", "C", "A", 0.0)
    gate.jams(60.0, [], [])  # calm, not yet for CALM_S
    assert c.dispatcher.givable([to_a]) == []
    gate.jams(CALM_S, [], [])
    assert not gate.holding and c.dispatcher.givable([to_a]) == [to_a]
    c.assigned["AGV2"] = Task("T2", "C", "G", 0.0)  # a task replaced, another taken away
    del c.assigned["AGV3"]
    fresh = Counter(t.dropoff for t in c.assigned.values())
    assert +c.assigned.unloading == fresh
    assert +c.assigned.bound == bound_for(c.assigned.values(), gate.dead_ends, gate.zones)


def test_a_task_held_by_its_jammed_dropoff_is_given_when_the_hold_ends():
    """The look that ends a port's hold on its dropoffs dispatches: a task waiting only for that
    is given at once to an idle AGV, not at the next release or idle AGV."""
    from agvfleet.domain import Task

    model = FleetModel(parsed({"name": "fork", "floor": _fork_floor(), "fleet": {"count": 8},
                               "coordinator": {"port_cap": "always", "policy": "euclidean"}}))
    model.env.run(until=0.5)  # (the AGVs have reported: idle)
    c, gate = model.coordinator, model.coordinator.port_caps
    cap = gate.limits()["A"]
    for k in range(1, cap + 1):
        c.assigned[f"AGV{k}"] = task = Task(f"T{k}", "C", "A", 0.0)
        c.assigned.loaded(task, 0.5)
    gate.jams(1.0, ["A"], [])
    to_a = Task("N1", "C", "A", 1.0)
    c.release(to_a)
    assert to_a in c.pending and to_a.agv_id is None  # held: A has its cap of tasks to unload there
    gate.jams(1.0 + CALM_S, [], [])
    assert not gate.holding and to_a not in c.pending
    assert to_a.agv_id is not None and c.assigned[to_a.agv_id] is to_a
