"""Issue 13 item 6: the geometric-mean lead time of ``estimated`` over ``euclidean``.

On the public floors shipped in agvfleet/floors (Open-RMF office, hotel, battle_royale; the
openTCS loop) with a few paper robots each, a battery-mixed fleet (SoC drawn in
[0.15, 1.0]), a Poisson task stream, ``SEEDS`` seeds per floor: the same fleet and tasks
under both policies. Prints per floor and over all layout-seeds the geometric mean of
lead(estimated) / lead(euclidean) with its 95 % interval (Student t on the log ratios).

    python benchmarks/leadtime_ratio.py [--seeds 10] [--until 3600] [--rate 25] [--wear 0] [--bimodal]
                                        [--coordinator '{"confidence_z": 2}']
                                        [--censored] [--half-worn 0.9] [--half-aged 0.6] [--floor grid:6x6:4 ...]
                                        [--rough 3] [--halts] [--parts] [--noise-free] [--movingai]

``--rate``: tasks per AGV-hour (default 25, beyond what these fleets serve: queues grow all
hour and the lead time is mostly queueing; 10 leaves them busy but keeping up).
``--wear W``: each AGV's tyre wear drawn in [0, W) -- AGVs that stay slower than the reference
all run, by an amount the L1 can only learn from their reports. ``--bimodal``: half the fleet in the knee of the battery curve (SoC 0.04-0.08, no charging),
half full -- costs that really differ. ``--coordinator``: more coordinator keys
(JSON) for both policies, e.g. the confidence-aware re-assignment. ``--censored``: the mean
over every task released, one not delivered by ``--until`` counted to then (a fleet that falls
behind completes older tasks the more of its backlog it clears). ``--half-worn W``: every
second AGV's tyres worn to W, the others new. ``--half-aged H``: every second AGV's pack at state
of health H (a share of its rated capacity; it also sags under load), the others new.
``--floor FLOOR:AGVS``: other floors. ``--movingai``: the MovingAI maps too. ``--parts``: per floor and policy, where a task's lead time
goes (waiting for an AGV, its AGV driving to the pickup, loading and driving to the dropoff; a task
not that far by ``--until`` counted to then) and the share of the tasks done by the odd AGVs (the
worn or aged ones). ``--noise-free``: the drive without its noise (every report exact): what
perfect reports would buy the learning controller.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from agvfleet.model import FleetModel
from agvfleet.physics import Physics, PhysicsParams
from agvfleet.scenario import parse_scenario
from agvfleet.sweep import gmean_ci

#: ``--parts``: a task's lead time in three parts (s), each from one time in tasks.csv to the next.
POLICIES = ("estimated", "euclidean")
PARTS = (("wait", "release_s", "assigned_s"), ("approach", "assigned_s", "pickup_s"), ("deliver", "pickup_s", "dropoff_s"))

FLOORS = {"office.building.yaml": 4, "hotel.building.yaml": 3, "battle_royale.building.yaml": 4,
          "plant_v6_loop.xml": 3}
#: ``--movingai``: the MovingAI maps of the shared floor samples too (their default 8 ports and 2
#: chargers), 6 paper robots each
MOVINGAI = {"warehouse-10-20-10-2-1.map": 6, "random-32-32-10.map": 6, "maze-32-32-4.map": 6}


def rough_zone(scenario, rng: np.random.Generator, surface: float) -> dict:
    """A ``surface`` event from the start: the arcs with both ends within a quarter of the floor's
    diagonal of a node drawn by ``rng`` (at least that node's own arcs) get friction ``surface``
    -- a rough or wet area the commissioning run did not see."""
    g = scenario.floor.graph
    pos = {n: (d["x"], d["y"]) for n, d in g.nodes(data=True)}
    xs, ys = zip(*pos.values())
    radius = 0.25 * math.hypot(max(xs) - min(xs), max(ys) - min(ys))
    nodes = sorted(g.nodes)
    centre = nodes[int(rng.integers(len(nodes)))]
    cx, cy = pos[centre]
    near = {n for n, (x, y) in pos.items() if math.hypot(x - cx, y - cy) <= radius}
    arcs = [[u, v] for u, v in g.edges if u in near and v in near] or \
        [[u, v] for u, v in g.edges if centre in (u, v)]
    return {"kind": "surface", "at": 0.0, "arcs": sorted(arcs), "surface": surface}


def lead(floor: str, agvs: int, seed: int, policy: str, until_s: float, bimodal: bool,
         extra: dict | None = None, rate_per_agv_h: float = 25.0, max_wear: float = 0.0,
         censored: bool = False, half_worn: float = 0.0, rough: float = 0.0, half_aged: float = 0.0,
         counts: dict | None = None, noise_free: bool = False, vehicle: str | None = None) -> float:
    """The mean lead time (s) of one run: ``floor`` (a file, or a ``grid:`` layout) with ``agvs``
    paper robots under ``policy``. ``censored``: over every task released, one not delivered by
    ``until_s`` counted to then. ``half_worn``: every second AGV's tyre wear (the others new).
    ``rough``: the friction of a rough zone (:func:`rough_zone`; 0: none). ``half_aged``: every
    second AGV's battery health (the others 1; 0: all new). ``counts``: the run's halts and
    completed tasks are added to its ``"halts"`` and ``"done"``, the tasks released to ``"tasks"``,
    the sums of their :data:`PARTS` (s) to theirs, and the tasks the odd AGVs (``AGV2``, ``AGV4``,
    ...) completed to ``"odd_done"``. ``noise_free``: the drive has no noise. ``vehicle``: the
    fleet's vehicle type (None: the paper robot)."""
    rng = np.random.default_rng(seed)
    if bimodal:
        socs = [float(rng.uniform(0.04, 0.08)) if i % 2 == 0 else float(rng.uniform(0.95, 1.0)) for i in range(agvs)]
    else:
        socs = [float(x) for x in rng.uniform(0.15, 1.0, size=agvs)]
    data = {"name": "lead", "seed": seed, "until": until_s,
            "floor": {"layout": floor} if floor.startswith("grid:") else {"file": floor},
            "fleet": {"count": agvs, "soc": [0.5, 0.5]},
            "tasks": {"generator": {"rate_per_hour": rate_per_agv_h * agvs, "until": until_s}},
            "coordinator": {"policy": policy, "charge_below": 0.0 if bimodal else 0.1, **(extra or {})}}
    s = parse_scenario(data, "lead.yaml")
    starts = [v.at for v in s.vehicles(np.random.default_rng(seed + 1))]
    wear = [float(x) for x in rng.uniform(0.0, max_wear, size=agvs)] if max_wear > 0 else [0.0] * agvs
    if half_worn > 0:
        wear = [half_worn if i % 2 else w for i, w in enumerate(wear)]
    data["fleet"] = [{"id": f"AGV{i + 1}", "at": at, "soc": soc, "tyre_wear": w,
                      **({"battery_health": half_aged} if half_aged > 0 and i % 2 else {}),
                      **({"type": vehicle} if vehicle else {})}
                     for i, (at, soc, w) in enumerate(zip(starts, socs, wear))]
    if rough > 0:
        data["events"] = [rough_zone(s, np.random.default_rng(seed + 2), rough)]
    physics = Physics(PhysicsParams(noise_sigma=0.0)) if noise_free else None
    result = FleetModel(parse_scenario(data, "lead.yaml"), physics=physics).run(progress=False)
    if counts is not None:
        _count(counts, result, until_s)
    if censored:
        tasks = result.tasks
        delivered = tasks.dropoff_s.where(tasks.status == "completed", until_s)
        return float((delivered - tasks.release_s).mean()) if len(tasks) else math.nan
    return result.summary["mean_lead_time_s"] or math.nan


def _count(counts: dict, result, until_s: float) -> None:
    """Add one run's halts, tasks and lead-time parts to ``counts`` (:func:`lead`)."""
    tasks = result.tasks
    done = tasks.status == "completed"
    odd = tasks.agv_id.str.fullmatch(r"AGV\d*[02468]")
    for key, n in (("halts", int((result.events.kind == "halt").sum())), ("done", int(done.sum())),
                   ("tasks", len(tasks)), ("odd_done", int((done & odd).sum()))):
        counts[key] = counts.get(key, 0) + n
    for part, start, end in PARTS:
        span = tasks[end].fillna(until_s) - tasks[start].fillna(until_s)
        counts[part] = counts.get(part, 0.0) + float(span.sum())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--until", type=float, default=3600.0, help="simulated s per run")
    parser.add_argument("--bimodal", action="store_true")
    parser.add_argument("--rate", type=float, default=25.0, help="tasks per AGV-hour (default 25)")
    parser.add_argument("--wear", type=float, default=0.0, help="tyre wear of each AGV drawn in [0, WEAR) (default 0)")
    parser.add_argument("--coordinator", type=json.loads, default={}, help="more coordinator keys, JSON")
    parser.add_argument("--half-worn", type=float, default=0.0, metavar="W",
                        help="every second AGV's tyre wear is W (0.9: 1.8 times slower), the others new")
    parser.add_argument("--half-aged", type=float, default=0.0, metavar="H",
                        help="every second AGV's pack at state of health H (0.6: 60 %% of its capacity), the others new")
    parser.add_argument("--floor", action="append", default=None, metavar="FLOOR:AGVS",
                        help="a floor (a shipped file or a grid: layout) and its fleet, instead of the four (repeatable)")
    parser.add_argument("--rough", type=float, default=0.0, metavar="SURFACE",
                        help="a rough zone (a quarter of the floor's box, placed per seed) of this friction from the start")
    parser.add_argument("--movingai", action="store_true", help="the MovingAI maps too (6 paper robots each)")
    parser.add_argument("--halts", action="store_true",
                        help="also print the halts and the tasks done (both policies' runs summed)")
    parser.add_argument("--parts", action="store_true",
                        help="also print, per policy, the mean wait, approach and delivery of a task and the odd AGVs' share")
    parser.add_argument("--noise-free", action="store_true", help="the drive without its noise (every report exact)")
    parser.add_argument("--censored", action="store_true",
                        help="lead time over every task released, one not delivered counted to --until")
    args = parser.parse_args(argv)
    seeds, until_s, bimodal, extra = args.seeds, args.until, args.bimodal, args.coordinator
    floors = FLOORS if not args.floor else {f.rsplit(":", 1)[0]: int(f.rsplit(":", 1)[1]) for f in args.floor}
    if args.movingai:
        floors = {**floors, **MOVINGAI}
    every, total = [], {policy: {} for policy in POLICIES}
    for floor, agvs in floors.items():
        ratios, counts = [], {policy: {} for policy in POLICIES}
        for k in range(seeds):
            seed = 1000 + k
            e, u = (lead(floor, agvs, seed, policy, until_s, bimodal, extra, args.rate, args.wear, args.censored,
                         args.half_worn, args.rough, args.half_aged, counts[policy], args.noise_free)
                    for policy in POLICIES)
            if math.isfinite(e) and math.isfinite(u) and u > 0:
                ratios.append(e / u)
        every += ratios
        for policy in POLICIES:
            for key, n in counts[policy].items():
                total[policy][key] = total[policy].get(key, 0) + n
        g, lo, hi = gmean_ci(ratios)
        print(f"{floor:32s} n={len(ratios):3d} gmean={g:.4f} [{lo:.4f}, {hi:.4f}]" + _halts(counts, args.halts), flush=True)
        if args.parts:
            print(_parts(counts))
    g, lo, hi = gmean_ci(every)
    print(f"{'all':32s} n={len(every):3d} gmean={g:.4f} [{lo:.4f}, {hi:.4f}]" + _halts(total, args.halts))
    if args.parts:
        print(_parts(total))


def _halts(counts: dict, shown: bool) -> str:
    """``--halts``: the halts and tasks done in the runs of both policies."""
    halts, done = (sum(c.get(key, 0) for c in counts.values()) for key in ("halts", "done"))
    return f"  halts {halts} in {done} tasks done" if shown else ""


def _parts(counts: dict) -> str:
    """``--parts``: per policy, the mean of each of a task's :data:`PARTS` and the odd AGVs' share."""
    lines = []
    for policy, c in counts.items():
        n = max(c.get("tasks", 0), 1)
        parts = "  ".join(f"{part} {c.get(part, 0.0) / n:7.1f} s" for part, _, _ in PARTS)
        share = c.get("odd_done", 0) / max(c.get("done", 0), 1)
        lines.append(f"    {policy:10s} {parts}  done by odd AGVs {share:.3f}")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
