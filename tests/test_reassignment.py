"""Re-assignment end to end: each rule seen by its effect on a run's assignments frame.

Every scenario is hand-made so that the rule under test decides the outcome. Each test
says in its docstring how it was checked to fail without its rule: the rule was broken in
a scratch copy of ``agvfleet/`` (``PYTHONPATH`` to the copy), the test run and seen to
fail, and the copy thrown away. The rules are those of the coordinator's re-assignment
(``reassign_choice`` and the re-check triggers):

* a report after an arc re-checks its AGV's task when the AGV's condition factor moved by
  more than half the margin since the task was last checked, at most every
  ``RECHECK_EVERY_S`` per task;
* an AGV turning idle re-checks at most ``TAKEOVER_CHECKS`` tasks it might take over;
* at most two switches per task; never back to an AGV that held the task.
"""

from __future__ import annotations

import math
from functools import lru_cache

import pytest

from builders import arcs, node, rows, run, scenario, tagged, task
from agvfleet.reassignment import MAX_SWITCHES, RECHECK_EVERY_S, TAKEOVER_CHECKS
from agvfleet.scenario import load_builtin, parse_scenario

#: At most this many re-assignments per task (``ReassignState.max_switches``; ``MAX_SWITCHES``
#: of the re-assignment module after the split: import it from there then).


def chain(ids: list[str]) -> list[dict]:
    """Arcs joining ``ids`` one after the other."""
    return arcs(*(f"{a}-{b}" for a, b in zip(ids, ids[1:])))


def factors_reported(model, result, agv_id: str, task_id: str) -> list[tuple[float, float]]:
    """(time, condition factor after the report) for each report ``agv_id`` made after an
    arc for ``task_id`` but the last: the L1's prediction for the next, never driven, arc
    is its characterisation times the factor (the ``predicted_s`` column)."""
    drives = tagged(result, agv_id, task_id).sort_values("end_s")
    ref = model.characterisation
    ends, tails, heads = drives.end_s.tolist(), drives["from"].tolist(), drives.to.tolist()
    predicted = drives.predicted_s.tolist()
    return [(ends[k], predicted[k + 1] / ref[tails[k + 1], heads[k + 1]]) for k in range(len(ends) - 1)]


# ============================================================ the paper's AGV#6 / AGV#7
def agv6_swap_unseen():
    """The built-in ``agv6-swap`` with AGV6's warm-ups left out (and its battery at 0.03):
    the coordinator has not seen AGV6 drive when T1 is released, so T1 goes to it, the
    nearest; its first report (B6 -> P4) shows how drained it is."""
    data = load_builtin("agv6-swap").to_dict()
    data["tasks"] = [t for t in data["tasks"] if not t["id"].startswith("W6")]
    data["fleet"][0]["soc"] = 0.03
    return parse_scenario(data, "agv6-swap-unseen.test")


@lru_cache(maxsize=None)
def agv6_run(policy: str):
    return run(agv6_swap_unseen(), policy=policy)


def test_builtin_agv6_swap_is_decided_at_the_first_assignment():
    """The built-in scenario as shipped: AGV6's warm-ups have taught the estimator before T1
    is released, so under ``estimated`` T1 goes straight to AGV7 (no re-assignment row) and
    under ``euclidean`` to the drained AGV6. (The swap as a re-assignment is the next test.)
    Checked: with nothing learned from the reports (``CostModel.agv_dependent`` forced False)
    T1 goes to AGV6 under ``estimated`` too."""
    for policy, holder in (("estimated", "AGV7"), ("euclidean", "AGV6")):
        _, res = run(load_builtin("agv6-swap"), policy=policy)
        t1 = rows(res, "T1")
        assert list(t1.kind) == ["assign"] and t1.agv_id[0] == holder, policy
        assert task(res, "T1").agv_id == holder and task(res, "T1").status == "completed"


def test_agv6_swap_is_a_real_swap_under_estimated_only():
    """T1 first goes to AGV6 (nearest, not yet seen drive); AGV6's first report moves T1 to
    AGV7 before AGV6 loads it -- a ``reassign`` row from AGV6 to AGV7. Under ``euclidean``
    nothing is learned and T1 stays with AGV6. Checked: with the report-triggered re-check
    removed (``_traversed`` never calling ``_recheck``) no re-assignment row appears."""
    model, es = agv6_run("estimated")
    t1 = rows(es, "T1")
    assert list(t1.kind) == ["assign", "reassign"]
    assert list(t1.agv_id) == ["AGV6", "AGV7"] and t1.previous_agv_id[1] == "AGV6"
    first_drive = tagged(es, "AGV6", "T1").end_s.min()
    assert t1.time_s[1] == pytest.approx(first_drive)  # on AGV6's first report
    assert task(es, "T1").agv_id == "AGV7" and task(es, "T1").status == "completed"
    assert task(es, "T1").pickup_s > t1.time_s[1]  # AGV6 never loaded it
    assert t1.cost_s[1] < (1 - model.config.reassign_margin) * t1.runner_up_cost_s[1]
    _, eu = agv6_run("euclidean")
    assert list(rows(eu, "T1").kind) == ["assign"] and task(eu, "T1").agv_id == "AGV6"
    assert eu.summary["reassignments"] == 0
    # and the swap pays: T1 is delivered earlier than by the drained AGV6
    assert task(es, "T1").dropoff_s < task(eu, "T1").dropoff_s


# ============================================================ the switch cap
def cap_chain():
    """T (P -> Q) goes to A, the only idle AGV, 20 arcs down a corridor. B, C and D are busy
    with pinned jobs that end beside the corridor ever nearer P, at about 15 s, 27 s and
    38 s; each in turn could take T over from the holder.

        A=N0 - N1 - ... - N10 - ... - N15 - ... - N19 - P - Q
                          |           |                 |
                          SB - RB     SC - RC           SD - RD
    """
    ids = [f"N{i}" for i in range(20)] + ["P"]
    nodes = [node(n, 100.0 * k, 0, "port" if n == "P" else "junction") for k, n in enumerate(ids)]
    nodes.append(node("Q", 2100.0, 0, "port"))
    arc_list = chain(ids) + arcs("P-Q")
    fleet = [{"id": "A", "at": "N0"}]
    tasks = [{"id": "T", "pickup": "P", "dropoff": "Q", "release": 1}]
    for agv, at, spur in (("B", 10, 300), ("C", 15, 600), ("D", 20, 900)):
        nodes += [node(f"S{agv}", 100.0 * at, -50, "port"), node(f"R{agv}", 100.0 * at, -50 - spur, "port")]
        arc_list += arcs(f"R{agv}-S{agv}", f"S{agv}-{ids[at]}")
        fleet.append({"id": agv, "at": f"R{agv}"})
        tasks.append({"id": f"W{agv}", "pickup": f"R{agv}", "dropoff": f"S{agv}", "release": 0, "agv": agv})
    return scenario("switch-cap", nodes, arc_list, fleet, tasks, seed=3, policy="euclidean")


def test_a_task_is_switched_at_most_the_cap():
    """T moves A -> B -> C as each turns idle nearer P; D, idle beside P while C still drives
    there, would beat C by far, but T has had its two switches. Checked: with the cap
    removed (``max_switches`` ignored in ``reassign_choice``) a third ``reassign`` row, to D,
    appears."""
    model, res = run(cap_chain())
    t = rows(res, "T")
    assert list(t.kind) == ["assign"] + ["reassign"] * MAX_SWITCHES
    assert list(t.agv_id) == ["A", "B", "C"] and list(t.previous_agv_id[1:]) == ["A", "B"]
    for k, agv in ((1, "B"), (2, "C")):  # each take-over the moment the taker turned idle
        assert t.time_s[k] == pytest.approx(task(res, f"W{agv}").dropoff_s)
    # D turned idle one arc from P long before C loaded T: a take-over would have paid
    d_idle = task(res, "WD").dropoff_s
    done = task(res, "T")
    assert done.agv_id == "C" and done.status == "completed"
    assert done.pickup_s - d_idle > 2 * model.characterisation[("SD", "P")]
    assert "D" not in set(res.assignments[res.assignments.task_id == "T"].agv_id)


# ============================================================ the re-check on reports
def slow_then_slower(f_arcs: int = 8):
    """D (full) drives ten 50 cm arcs to P through slow zones: its first arc x1.5, the rest
    x4 (it creeps), so its condition factor rises on its first two reports. F waits idle
    ``f_arcs`` 100 cm arcs from P: worse than D as first believed, better once D's second
    report is in.

        D0 - D1 - ... - D9 - P - Q
                             |
                             F7 ... F0 (F)
    """
    ids = [f"D{i}" for i in range(10)]
    way = ids + ["P"]
    fs = [f"F{i}" for i in range(f_arcs)]
    nodes = [node(n, -50.0 * (10 - k), 0) for k, n in enumerate(ids)] + [node("P", 0, 0, "port"),
                                                                         node("Q", 100, 0, "port")]
    nodes += [node(n, 0, 100.0 * (f_arcs - k)) for k, n in enumerate(fs)]
    events = [{"kind": "slow", "at": 0, "until": 600, "arcs": [["D0", "D1"]], "factor": 1.5},
              {"kind": "slow", "at": 0, "until": 600, "arcs": [[a, b] for a, b in zip(way[1:], way[2:])],
               "factor": 4.0}]
    fleet = [{"id": "D", "at": "D0", "soc": 1.0}, {"id": "F", "at": "F0", "soc": 1.0}]
    tasks = [{"id": "T", "pickup": "P", "dropoff": "Q", "release": 1}]
    return scenario("recheck-every", nodes, chain(way) + arcs("P-Q") + chain(fs + ["P"]), fleet, tasks, seed=4,
                    events=events, policy="estimated", reassign_margin=0.10, switch_needs_report=False,
                    fleet_prior=False)  # the paper's rule: F, not seen drive, is believed fresh


def test_a_task_is_rechecked_on_reports_at_most_every_recheck_interval():
    """D's first report (factor up by a third) re-checks T: F is not better by the margin yet.
    D's second report, less than ``RECHECK_EVERY_S`` later, shows a factor up by half again,
    at which F *is* better by the margin (worked out below from the characterisation) -- but
    the task was checked too recently. The switch comes on D's first report at least
    ``RECHECK_EVERY_S`` after the first check. Checked: without the interval (``_traversed``
    not looking at ``_checked_s``) T moves on D's second report and this test fails."""
    model, res = run(slow_then_slower())
    cfg = model.config
    t = rows(res, "T")
    assert list(t.kind) == ["assign", "reassign"] and list(t.agv_id) == ["D", "F"]
    drives = tagged(res, "D", "T").sort_values("end_s")
    ends = drives.end_s.tolist()
    (t1, f1), (t2, f2) = factors_reported(model, res, "D", "T")[:2]
    assert abs(f1 - 1.0) > 0.5 * cfg.reassign_margin  # the first report re-checks
    assert t2 - t1 < RECHECK_EVERY_S and abs(f2 - f1) > 0.5 * cfg.reassign_margin * f1  # news, but too soon
    # at D's second report, F (idle, unmoved: the switch row's cost) already beat D by the margin
    ref = model.characterisation
    second = drives.iloc[1].to
    way = [f"D{i}" for i in range(10)] + ["P"]
    rest = way[way.index(second):] + ["Q"]
    d_believed = f2 * sum(ref[(a, b)] for a, b in zip(rest, rest[1:])) + cfg.load_s + cfg.unload_s
    assert t.cost_s[1] < (1 - cfg.reassign_margin) * d_believed
    # ... yet T moved only on the first report RECHECK_EVERY_S after the first check
    first_allowed = next(e for e in ends if e - t1 >= RECHECK_EVERY_S)
    assert t.time_s[1] == pytest.approx(first_allowed)
    assert task(res, "T").agv_id == "F" and task(res, "T").status == "completed"


# ============================================================ take-over limit, half-margin trigger
def star(distractors: int, watcher: bool = True):
    """F ends its pinned job W at the hub X at about 22 s. Then ``distractors`` tasks T1..Tk
    are held by full AGVs on their way (H1..Hk, on schedule: F is a little worse than each),
    and TS by the drained S, far behind what the coordinator believed when it gave TS out
    (F beats S by far). Each task's pickup is a spoke of X: 3 arcs (TS: 5) of 100 cm from X,
    then 50 cm arcs to where its holder starts. With ``watcher`` Z waits idle far off, so
    that S's first report (its factor jumps) re-checks TS -- with no better AGV then.
    """
    nodes = [node("X", 0, 0, "port"), node("Y", 0, -460, "port")]
    arc_list = arcs("X-Y")
    fleet = [{"id": "F", "at": "Y"}]
    tasks = [{"id": "W", "pickup": "Y", "dropoff": "X", "release": 0, "agv": "F"}]
    if watcher:
        nodes.append(node("Z", -2000, -460))
        arc_list += arcs("Z-Y")
        fleet.append({"id": "Z", "at": "Z"})
    spokes = [(f"T{k}", f"H{k}", 3, 14, 1.0) for k in range(1, distractors + 1)] + [("TS", "S", 5, 16, 0.03)]
    for k, (task_id, agv, out_arcs, in_arcs, soc) in enumerate(spokes):
        angle = math.pi * (k + 0.5) / len(spokes)
        ux, uy = math.cos(angle), math.sin(angle)
        way = [f"{task_id}a{j}" for j in range(1, out_arcs)] + [f"P{task_id}"] + \
              [f"{task_id}h{j}" for j in range(1, in_arcs + 1)]
        dist = [100.0 * j for j in range(1, out_arcs + 1)] + [100.0 * out_arcs + 50.0 * j for j in range(1, in_arcs + 1)]
        for name, d in zip(way, dist):
            nodes.append(node(name, round(ux * d, 3), round(uy * d, 3), "port" if name == f"P{task_id}" else "junction"))
        end = 100.0 * out_arcs
        nodes.append(node(f"Q{task_id}", round(ux * end - uy * 100, 3), round(uy * end + ux * 100, 3), "port"))
        arc_list += chain(["X"] + way) + arcs(f"P{task_id}-Q{task_id}")
        fleet.append({"id": agv, "at": way[-1], "soc": soc})
        tasks.append({"id": task_id, "pickup": f"P{task_id}", "dropoff": f"Q{task_id}", "release": 1})
    return scenario("takeover-limit", nodes, arc_list, fleet, tasks, seed=5, policy="estimated")


@lru_cache(maxsize=None)
def star_run(distractors: int, watcher: bool = True):
    return run(star(distractors, watcher))


@pytest.mark.parametrize("distractors", [TAKEOVER_CHECKS - 1, TAKEOVER_CHECKS])
def test_an_agv_turning_idle_rechecks_at_most_the_takeover_limit(distractors):
    """F turns idle at X. It could take TS over by far, but it re-checks only the
    ``TAKEOVER_CHECKS`` most promising tasks by its bound, and the distractors look more
    promising (their holders are believed nearer done). With fewer distractors than the
    limit TS is among those checked and F takes it over at once; with as many as the limit
    it is not (a later report of S may still move it). Checked: with every promising task
    re-checked (``promising[:TAKEOVER_CHECKS]`` -> ``promising``) F takes TS over at once
    with ``TAKEOVER_CHECKS`` distractors too."""
    _, res = star_run(distractors)
    idle_at = task(res, "W").dropoff_s
    moves = res.assignments[res.assignments.kind == "reassign"]
    assert not (moves.task_id.str.startswith("T") & (moves.task_id != "TS")).any()  # the distractors stay
    at_once = moves[(moves.time_s - idle_at).abs() < 1e-9]
    if distractors < TAKEOVER_CHECKS:
        assert list(zip(at_once.task_id, at_once.agv_id, at_once.previous_agv_id)) == [("TS", "F", "S")]
    else:
        assert at_once.empty
        assert task(res, "TS").pickup_s > idle_at + 10.0  # F, idle at X, would have been there long before


def test_a_report_rechecks_only_when_the_condition_moved_by_half_the_margin():
    """The take-over limit keeps F from checking TS when it turns idle; after that only S's
    own reports can move TS, and each does only if S's factor moved by more than half the
    margin since TS was last checked (and ``RECHECK_EVERY_S`` has passed). Without Z, TS was
    last checked when it was given out (factor 1): S's first report after F turned idle
    moves it. With Z, S's first report was a check (no better AGV then): TS moves on the
    first report whose factor has moved by more than half the margin from that one's,
    later. The expected switch time is worked out from S's reported factors (``predicted_s``).
    Checked: with the half-margin condition removed TS moves on S's first report after F
    turned idle in both runs; with the full margin in its place it moves later than expected."""
    for watcher in (False, True):
        model, res = star_run(TAKEOVER_CHECKS, watcher)
        cfg, ref = model.config, model.characterisation
        idle_at = task(res, "W").dropoff_s
        ts = rows(res, "TS")
        assert list(ts.kind) == ["assign", "reassign"] and ts.agv_id[1] == "F", watcher
        switch = ts.time_s[1]
        # S's factor on each report; on the last (the switch) from the switch row: S's believed
        # completion is its factor x the characterised rest of its way, plus the handling
        reports = [(t, f) for t, f in factors_reported(model, res, "S", "TS") if t < switch - 1e-9]
        stop = tagged(res, "S", "TS").sort_values("end_s").iloc[-1]
        assert stop.end_s == pytest.approx(switch)  # the switch is on a report of S
        way = [f"TSh{j}" for j in range(16, 0, -1)] + ["PTS", "QTS"]
        rest = way[way.index(stop.to):]
        handling = cfg.load_s + cfg.unload_s
        reports.append((switch, (ts.runner_up_cost_s[1] - handling) / sum(ref[a, b] for a, b in zip(rest, rest[1:]))))
        last, checked, expected = 1.0, -math.inf, None
        for time_s, factor in reports:
            news = abs(factor - last) > 0.5 * cfg.reassign_margin * last and time_s - checked >= RECHECK_EVERY_S
            if news and (watcher or time_s > idle_at):  # a check needs an idle AGV: Z, or F once idle
                last, checked = factor, time_s
                if time_s > idle_at:
                    expected = time_s
                    break
        assert expected == pytest.approx(switch), watcher
        between = [t for t, _ in reports if idle_at < t < switch]
        assert bool(between) is watcher  # with Z, S reported after F turned idle without moving TS


# ============================================================ never handed back
def both_drained(fleet_prior: bool = False):
    """D (drained) six 50 cm arcs from P gets T, the nearer by the characterisation; its first
    report shows its state and T moves to F, eight 100 cm arcs off; F is drained too, which
    its first report shows -- now D, stopped one arc on, would be the better again. (The paper's
    rule, ``fleet_prior`` false: F is believed fresh until it reports.)

        D0 - D1 - ... - D7 - P - F5 ... F0
                             |
                             Q
    """
    ds, fs = [f"D{i}" for i in range(8)], [f"F{i}" for i in range(6)]
    nodes = [node(n, -50.0 * (8 - k), 0) for k, n in enumerate(ds)] + [node("P", 0, 0, "port"),
                                                                        node("Q", 0, -100, "port")]
    nodes += [node(n, 100.0 * (6 - k), 0) for k, n in enumerate(fs)]
    arc_list = chain(ds + ["P"]) + chain(fs + ["P"]) + arcs("P-Q")
    fleet = [{"id": "D", "at": "D0", "soc": 0.03}, {"id": "F", "at": "F0", "soc": 0.03}]
    tasks = [{"id": "T", "pickup": "P", "dropoff": "Q", "release": 1}]
    return scenario("hand-back", nodes, arc_list, fleet, tasks, seed=4, policy="estimated",
                    switch_needs_report=False, fleet_prior=fleet_prior)


def test_a_task_is_never_handed_back_to_the_agv_it_was_taken_from():
    """T moves D -> F on D's first report; F's first report shows F as slow, and D (idle) would
    beat F by the margin, but D held T before: T stays with F. Checked: with the hysteresis
    removed (``agv in held`` dropped from ``reassign_choice``) a third row hands T back to D."""
    _, res = run(both_drained())
    t = rows(res, "T")
    assert list(t.kind) == ["assign", "reassign"] and list(t.agv_id) == ["D", "F"]
    assert t.time_s[1] == pytest.approx(tagged(res, "D", "T").end_s.min())
    assert len(tagged(res, "F", "T")) > 1  # F reported (and was re-checked) on its way
    assert task(res, "T").agv_id == "F" and task(res, "T").status == "completed"


def breakdown_return(slow_first_arc: bool):
    """B, six 100 cm arcs from P, gets T; it breaks down on its second arc, T goes back to the
    queue and to N (ten arcs off, the only AGV free); B is repaired 5 s later, nearer P than
    N. With ``slow_first_arc`` B's first arc is a slow zone, so its first report re-checks T
    (N idle, not better) before the breakdown; without, T is never re-checked before.

        B0 - ... - B5 - P - N9 ... N0
                        |
                        Q
    """
    bs, ns = [f"B{i}" for i in range(6)], [f"N{i}" for i in range(10)]
    nodes = [node(n, -100.0 * (6 - k), 0) for k, n in enumerate(bs)] + [node("P", 0, 0, "port"),
                                                                         node("Q", 0, -100, "port")]
    nodes += [node(n, 100.0 * (10 - k), 0) for k, n in enumerate(ns)]
    events = [{"kind": "breakdown", "at": 6.0, "agv": "B", "repair_s": 5.0}]
    if slow_first_arc:
        events.append({"kind": "slow", "at": 0, "until": 600, "arcs": [["B0", "B1"]], "factor": 1.5})
    fleet = [{"id": "B", "at": "B0"}, {"id": "N", "at": "N0"}]
    tasks = [{"id": "T", "pickup": "P", "dropoff": "Q", "release": 1}]
    return scenario("returned", nodes, chain(bs + ["P"]) + chain(ns + ["P"]) + arcs("P-Q"), fleet, tasks, seed=4,
                    events=events, policy="estimated")


def check_returned_task_stays_away(res) -> None:
    back = res.events[res.events.kind == "task_returned"]
    assert list(zip(back.agv_id, back.detail)) == [("B", "T")]
    t = rows(res, "T")
    assert list(t.kind[:2]) == ["assign", "assign"] and list(t.agv_id[:2]) == ["B", "N"]
    repaired = res.events[(res.events.kind == "repaired") & (res.events.agv_id == "B")].time_s.iloc[0]
    assert repaired < task(res, "T").pickup_s  # B was free again before T was loaded
    assert "B" not in set(t.agv_id[2:]), "T was handed back to B, which returned it"
    assert task(res, "T").agv_id == "N" and task(res, "T").status == "completed"


def test_a_task_returned_by_a_broken_agv_is_not_handed_back_once_it_was_checked():
    """T was re-checked while B held it (B's slow first arc), so B is among T's holders:
    repaired and idle nearer P than N, B does not take T back. Checked: with the hysteresis
    removed from ``reassign_choice`` B takes T over from N when repaired."""
    _, res = run(breakdown_return(slow_first_arc=True))
    check_returned_task_stays_away(res)


def test_a_task_returned_by_a_broken_agv_is_never_handed_back_to_it():
    """The same without a re-check before the breakdown. Before the fix (issue 14) the task had
    no holders entry until its first re-check, so B, repaired, took T back from N by a
    ``reassign`` row; every assignment now notes its holder."""
    _, res = run(breakdown_return(slow_first_arc=False))
    check_returned_task_stays_away(res)


# ============================================================ batch mode
def batch_then_slow():
    """T1 (P1 -> D1) and T2 (P2 -> D2) released together. The batch gives T1 to AX (drained,
    not seen drive yet: the nearest) and T2 to AW; AX's first report moves T1 to AY.

        AY(Y) - P1 - AX(X) - K - P2 - AW(W)
                |                |
                D1               D2
    """
    nodes = [node("Y", 0, 0), node("P1", 60, 0, "port"), node("X", 100, 0), node("K", 200, 0),
             node("P2", 300, 0, "port"), node("D1", 60, 100, "port"), node("D2", 300, 100, "port"), node("W", 500, 0)]
    tasks = [{"id": "T1", "pickup": "P1", "dropoff": "D1", "release": 5},
             {"id": "T2", "pickup": "P2", "dropoff": "D2", "release": 5}]
    fleet = [{"id": "AY", "at": "Y"}, {"id": "AX", "at": "X", "soc": 0.03}, {"id": "AW", "at": "W"}]
    return scenario("batch-reassign", nodes, arcs("Y-P1", "P1-X", "X-K", "K-P2", "P1-D1", "P2-D2", "W-P2"), fleet,
                    tasks, seed=3, policy="estimated", batch=True, switch_needs_report=False)


def test_a_task_assigned_by_the_batch_is_reassigned():
    """Batch mode assigns jointly, but what it assigns is re-checked as in one-by-one mode:
    AX's first report moves T1 to AY. Checked: with batch-assigned tasks kept out of the
    re-assignable set (``_assign`` not adding them to ``unloaded`` when ``config.batch``)
    no ``reassign`` row appears."""
    model, res = run(batch_then_slow())
    assert model.config.batch
    first = res.assignments[res.assignments.kind == "assign"]
    assert (first.time_s == 5.0).all() and dict(zip(first.task_id, first.agv_id)) == {"T1": "AX", "T2": "AW"}
    t1 = rows(res, "T1")
    assert list(t1.kind) == ["assign", "reassign"] and list(t1.agv_id) == ["AX", "AY"]
    assert t1.time_s[1] == pytest.approx(tagged(res, "AX", "T1").end_s.min())
    assert (res.tasks.status == "completed").all() and task(res, "T1").agv_id == "AY"
