"""FleetModel: the shop floor, the agents and a simpy clock, wired together.

simpy owns time (every AGV is a simpy process); Mesa owns the agents and the data
collection: :meth:`FleetModel.step` advances the simpy clock by ``step_s`` seconds
and collects, so Mesa's tooling (DataCollector, a SolaraViz page) works as usual.
All randomness comes from the model's seeded generator ``self.rng``.

Example
-------
>>> from agvfleet.scenario import load_builtin
>>> result = FleetModel(load_builtin("paper-fig"), seed=1).run()
>>> result.summary["tasks"]["open"]
0
"""

from __future__ import annotations

import math
import os
import sys

import mesa

from agvfleet.agents import AGV, Port
from agvfleet.bulk import arcs_of, collections_rare, gc_paused
from agvfleet.checks import is_number
from agvfleet.commissioning import characterise
from agvfleet.coordinator import Coordinator
from agvfleet.domain import AssignKind, Task, TaskStatus
from agvfleet.pending import release_order
from agvfleet.physics import Physics, StandardNormals
from agvfleet.records import (AssignmentRow, EventRow, Records, RunRecords, RunResult, TaskRow, TraversalRow,
                              run_summary)
from agvfleet.scenario import Scenario
from agvfleet.stopping import StopFlag, StoppableEnvironment
from agvfleet.streaming import RecordStream
from agvfleet.traffic import make_rule

#: With no ``until``, a run stops this long after the last release at the latest;
#: tasks not ended by then fail with reason "not served by the horizon".
HORIZON_AFTER_LAST_RELEASE_S = 24 * 3600.0


class FleetModel(mesa.Model):
    """A fleet of AGVs on a shop floor, run on a simpy clock.

    Parameters
    ----------
    scenario : Scenario
        Floor, fleet, tasks and coordinator settings (see :mod:`agvfleet.scenario`).
    seed, until_s, policy, estimator, traffic : optional
        Override the scenario's values (the CLI flags).
    step_s : float
        Simulated seconds per Mesa step (data collection interval).
    physics : Physics, optional
        The ground truth (default: the Table-I calibration).
    collect_agents : bool
        Also collect per-AGV SoC and state at every step (costly for large fleets).
    stream_to : path, optional
        Write the traversals, assignments and events into this folder in chunks as the run
        goes (memory flat in the run's length; :mod:`agvfleet.streaming`) instead of keeping
        them in ``self.records``; the result's frames are read back from the files.
    record_format : str
        ``csv`` (default) or ``parquet``: the format of the streamed tables.
    stop : StopFlag, optional
        Once set (a signal handler, :func:`agvfleet.stopping.stop_on_signals`), the run ends at
        the current event; its summary says ``"complete": false``.
    """

    @gc_paused  # start-up builds large structures and no garbage cycles (agvfleet.bulk.gc_paused)
    def __init__(self, scenario: Scenario, *, seed: int | None = None, until_s: float | None = None,
                 policy: str | None = None, estimator: str | None = None, traffic: str | None = None,
                 step_s: float = 10.0,
                 physics: Physics | None = None, collect_agents: bool = False,
                 stream_to: str | os.PathLike | None = None, record_format: str = "csv",
                 stop: StopFlag | None = None):
        if not is_number(step_s) or not 0.0 < float(step_s) < math.inf:
            raise ValueError(f"step_s={step_s!r} must be a number of seconds > 0")
        scenario = scenario.with_overrides(seed=seed, until_s=until_s, policy=policy, estimator=estimator,
                                           traffic=traffic)
        super().__init__(rng=scenario.seed)
        self.scenario = scenario
        self.floor = scenario.floor
        self.config = scenario.coordinator
        self.until_s = scenario.until_s
        self.step_s = float(step_s)
        self.env = StoppableEnvironment(stop)
        self.physics = physics or Physics()
        self._physics_by_type: dict[str, Physics] = {}
        # the drive noise: the model's own draws, fetched in blocks (drawn lazily, so the
        # set-up draws below keep their places in the stream)
        self.noise = StandardNormals(self.rng)
        self.records: Records = RunRecords() if stream_to is None else RecordStream(stream_to, record_format)
        self.floor_events = None  # the floor's changes (agvfleet.events), when the scenario has any
        self.arc_data = {(u, v): (d["length"], d["surface"]) for u, v, d in arcs_of(self.floor.graph)}
        commissioning_rng = self.rng.spawn(1)[0]
        # commissioning with a vehicle of the fleet's (first) type
        self.characterisation = characterise(self.floor, self.physics_for(scenario.reference_type), commissioning_rng)
        self.coordinator = Coordinator(self, self.config, self.characterisation)
        self.traffic_rule = make_rule(self.config.traffic, self)
        self.traffic = self.traffic_rule.traffic  # the node reservations (conflicts, deadlocks)
        self.ports = {n: Port(self, n, self.config.load_s, self.config.unload_s) for n in self.floor.ports}
        self.agvs: dict[str, AGV] = {}
        self.vehicle_specs = scenario.vehicles(self.rng)
        for spec in self.vehicle_specs:
            self.agvs[spec.id] = AGV(self, spec)
        self.tasks: list[Task] = [Task(t.id, t.pickup, t.dropoff, t.release_s, t.agv, load=t.load)
                                  for t in scenario.tasks(self.rng)]
        self._ended = 0
        self._done = self.env.event()
        if not self.tasks:
            self._done.succeed()
        self.last_release_s = max((t.release_s for t in self.tasks), default=0.0)
        self.halts = 0
        self.completed_tasks = 0  # kept by task_ended: data collection never scans the tasks
        if scenario.events or scenario.faults is not None:
            from agvfleet.events import start_events

            horizon = self.until_s if self.until_s is not None else self.last_release_s + HORIZON_AFTER_LAST_RELEASE_S
            self.floor_events = start_events(self, scenario.events, scenario.faults, horizon)
        self.env.process(self._releaser())
        self.datacollector = _data_collector(collect_agents)
        self.datacollector.collect(self)

    def physics_for(self, vehicle_type: str) -> Physics:
        """The ground truth of a vehicle type: the model's physics scaled by the type's datasheet
        (:meth:`agvfleet.vehicles.VehicleType.physics`; the paper robot's is ``self.physics``)."""
        found = self._physics_by_type.get(vehicle_type)
        if found is None:
            found = self._physics_by_type[vehicle_type] = self.scenario.vehicle_type(vehicle_type).physics(self.physics)
        return found

    # ---------------------------------------------------------------- run
    @property
    def finished(self) -> bool:
        """With ``until``: the clock reached it; without: every task has ended."""
        if self.until_s is not None:
            return self.env.now >= self.until_s
        return self._done.triggered

    def step(self) -> None:
        """Advance the simpy clock by ``step_s`` (or to the end) and collect data."""
        target = self.env.now + self.step_s
        if self.until_s is not None:
            target = min(target, self.until_s)
        else:
            target = min(target, self.last_release_s + HORIZON_AFTER_LAST_RELEASE_S)
        if target > self.env.now:
            stop = self.env.timeout(target - self.env.now)
            self.env.run(until=stop if self.until_s is not None else self._done | stop)
        self.datacollector.collect(self)
        if self.until_s is None and self.env.now >= self.last_release_s + HORIZON_AFTER_LAST_RELEASE_S:
            for task in self.tasks:
                if not task.ended:
                    why = self._open_why(task)
                    if why is None and not task.agv_id and self.traffic_rule.stuck:
                        why = f"stuck AGVs: {' '.join(sorted(self.traffic_rule.stuck))}"
                    self.fail_task(task, "not served by the horizon" + (f" ({why})" if why else ""))
            self.running = False
        if self.finished:
            self.running = False

    def run(self, progress: bool | None = None) -> RunResult:
        """Run to the end (``until`` or every task ended) and return the results."""
        total = self.until_s if self.until_s is not None else None
        bar = _progress(total, progress)
        with collections_rare():  # (the result too: a full pass over the run's heap finds next to nothing)
            while self.running and not self.finished and not self.env.stopped:
                before = self.env.now
                self._skip_quiet_steps()
                self.step()
                if bar is not None:
                    bar.update(self.env.now - before)
            if bar is not None:
                bar.close()
            return self.result()

    def _skip_quiet_steps(self) -> None:
        """Move the clock over whole steps in which nothing is scheduled (a task released
        hours later, an idle fleet before ``until``): the data collector would record the
        same row each time, and a long quiet stretch would cost a step per ``step_s``."""
        env = self.env
        while env.peek() <= env.now and not env.stopped:  # what is due now first (e.g. the last step's stop condition)
            env.step()
        now = env.now
        end = self.until_s if self.until_s is not None else self.last_release_s + HORIZON_AFTER_LAST_RELEASE_S
        quiet = min(env.peek(), end) - now
        skip = self.step_s * math.floor(quiet / self.step_s) - self.step_s  # the last step runs as usual
        if skip > 0.0:
            env.run(until=now + skip)

    # ------------------------------------------------------------- events
    def _releaser(self):
        """Release tasks at their times; tasks released together are dispatched together
        (so that batch assignment sees them all)."""
        queue = sorted(self.tasks, key=release_order)
        k = 0
        while k < len(queue):
            release_s = queue[k].release_s
            if release_s > self.env.now:
                yield self.env.timeout(release_s - self.env.now)
            while k < len(queue) and queue[k].release_s == release_s:
                self.coordinator.release(queue[k], dispatch=False)  # a pinned AGV is in the fleet (scenario check)
                k += 1
            self.coordinator.dispatch()
            self.check_starvation(self.env.now)

    def task_ended(self, task: Task) -> None:
        self._ended += 1
        if task.status == TaskStatus.COMPLETED:
            self.completed_tasks += 1
        self.coordinator.drop_unloaded(task)
        if self._ended == len(self.tasks) and not self._done.triggered:
            self._done.succeed()

    def fail_task(self, task: Task, reason: str) -> None:
        if task.ended:
            return
        task.status = TaskStatus.FAILED
        task.reason = reason
        self.coordinator.pending.withdraw(task)  # (no-op if not queued)
        self.ports[task.pickup].withdraw(task)
        self.record_event("task_failed", None, task.pickup, f"{task.task_id}: {reason}")
        self.task_ended(task)

    def check_starvation(self, now: float) -> None:
        """Fail pending tasks that no AGV can ever serve (every AGV halted)."""
        if self.halts < len(self.agvs):  # halts counts each AGV once: it never restarts
            return
        for task in list(self.coordinator.pending):
            self.fail_task(task, "no operational AGV left")

    # ------------------------------------------------------------ records
    def record_traversal(self, agv: AGV, u: str, v: str, start_s: float, drive, predicted_s: float,
                         wait_s: float, task: Task | None, completed: bool) -> None:
        self.records.traversals.append(TraversalRow(
            start_s - wait_s, self.env.now, agv.agv_id, u, v, drive.duration_s, predicted_s, drive.soc_start,
            drive.soc_end, wait_s, drive.level_start, task.task_id if task is not None else "", completed,
            # the L1's predicted charge of the arc, and the charge the physics drew (SoC)
            self.coordinator.energy.last_prediction(agv.agv_id) if completed else math.nan,
            drive.soc_start - drive.soc_end))

    def record_assignment(self, now: float, task: Task, agv_id: str, previous: str | None, kind: AssignKind,
                          decision) -> None:
        self.records.assignments.append(AssignmentRow(
            now, task.task_id, agv_id, previous or "", kind, self.config.policy, decision.cost_s,
            decision.runner_up_agv_id or "",
            decision.runner_up_cost_s if decision.runner_up_cost_s is not None else math.nan))

    def record_event(self, kind: str, agv: AGV | None, node: str, detail: str = "") -> None:
        if kind == "halt":
            self.halts += 1
        self.records.events.append(EventRow(self.env.now, kind, agv.agv_id if agv is not None else "", node, detail))

    # ------------------------------------------------------------ results
    def result(self) -> RunResult:
        """End the run's bookkeeping (waits still going on, tasks not ended) and return the
        summary and the tables (:func:`agvfleet.records.run_summary`)."""
        now = self.env.now
        for agv in self.agvs.values():  # waits still going on, or followed by no traversal
            agv.end_waits("until the end of the run")
            if agv.on_arc is not None and agv.on_arc[4] > 0.0:  # the arc after it is not done: no row holds it
                u, v, start_s, _, waited = agv.on_arc
                self.record_event("wait", agv, u, f"{waited:.6f} s, then it drove {u}->{v} from {start_s:.6f} s, "
                                                  "still on the arc at the end of the run")
        for task in self.tasks:
            if not task.ended:
                if task.release_s > now:
                    task.reason = "released after the end of the run"
                else:  # (asked before the status is open: a loaded task's AGV is cut off from its dropoff)
                    task.reason = self._open_why(task) or task.reason
                task.status = TaskStatus.OPEN
        tasks = [TaskRow.of(t) for t in self.tasks]
        return self.records.finish(tasks, run_summary(self, tasks), self.floor)

    def _open_why(self, task: Task) -> str | None:
        """Why ``task`` is not done now, when arcs believed closed keep it from being done or its
        AGV is stuck (the traffic rule found nothing to clear its way); None: neither."""
        cut_off = self.coordinator.dispatcher.cut_off_why(task)
        if cut_off is not None or not task.agv_id:
            return cut_off
        why = self.traffic_rule.stuck.get(task.agv_id)
        return f"its AGV {task.agv_id} is stuck: {why}" if why else None


def run_scenario(scenario: Scenario, out_dir=None, **overrides) -> RunResult:
    """Run a scenario (with CLI-style overrides) and write its files when ``out_dir`` is given
    (``figures=False``: no floor.png). ``stream_to=out_dir`` (and ``record_format``, ``stop``:
    see :class:`FleetModel`) streams the tables into it as the run goes."""
    progress = overrides.pop("progress", None)
    figures = overrides.pop("figures", True)
    if overrides.get("stream_to") is not None and out_dir is None:
        out_dir = overrides["stream_to"]
    with collections_rare():  # (writing the files too)
        result = FleetModel(scenario, **overrides).run(progress=progress)
        if out_dir is not None:
            result.write(out_dir, figures=figures)
    return result


def _data_collector(collect_agents: bool) -> mesa.DataCollector:
    """What Mesa collects every step: the clock, completed and pending tasks, idle AGVs and the
    mean SoC (with ``collect_agents`` also each AGV's SoC and state)."""
    return mesa.DataCollector(
        model_reporters={
            "time_s": lambda m: m.env.now,
            "completed": lambda m: m.completed_tasks,
            "pending": lambda m: len(m.coordinator.pending),
            "idle_agvs": lambda m: len(m.coordinator.idle),
            "mean_soc": lambda m: math.fsum(a.soc for a in m.agvs.values()) / len(m.agvs) if m.agvs else math.nan,
        },
        agenttype_reporters={AGV: {"soc": "soc", "state": "state"}} if collect_agents else None,
    )


def _progress(total: float | None, enabled: bool | None):
    """A tqdm bar over simulated seconds on stderr, only on a terminal."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="sim s", file=sys.stderr, mininterval=2.0, delay=2.0, leave=False)
