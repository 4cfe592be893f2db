"""Running a sweep's runs: one task per run, in this process or on Dask distributed.

:func:`run_task` is what a worker executes: it parses the run's scenario, runs the model and
returns the summary's scalars (:func:`summary_scalars`) with the run's wall time; a run
that raises is returned as ``status: failed`` with a one-line ``error``, so one bad cell
never stops a sweep. :func:`execute` hands the runs to

* ``"serial"``: this process, one after the other (tests, debugging, equality checks);
* ``None``: an embedded :class:`distributed.LocalCluster` (processes, one worker per core or
  ``workers``, one thread each), closed when the runs are done;
* ``"tcp://HOST:PORT"``: an existing Dask scheduler (``dask scheduler`` / ``dask worker``);
* a :class:`distributed.Client`: used as it is (left open).

The same :func:`run_task` runs either way, and a run is deterministic (its seed is in its
scenario), so a task that Dask re-runs after losing a worker gives the same result. Dask
re-runs the tasks of a lost worker elsewhere; a task whose workers keep dying
(``distributed.scheduler.allowed-failures``, default 3) is recorded as failed with Dask's
``KilledWorker`` as its error. Results come back to this process (the client), in the
order they finish; ``on_result(spec, outcome)`` is called for each as it arrives.

Example
-------
>>> from agvfleet.scenario import load_builtin
>>> from agvfleet.sweep.spec import make_run
>>> out = run_task(make_run(load_builtin("paper-fig"), seed=1))
>>> out["status"], out["values"]["tasks.completed"], out["wall_s"] > 0
('ok', 18, True)
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from typing import Any, Callable, Iterator, Sequence

from agvfleet import __version__
from agvfleet.checks import is_whole
from agvfleet.sweep.spec import RunSpec

__all__ = ["run_task", "summary_scalars", "execute", "failed_outcome", "default_workers", "SweepError"]

#: summary.json entries that are not one number per run: the seed is a column of its own, the
#: per-AGV states and the estimator's parameters are not scalars (sweep them by a grid key).
SKIPPED_SUMMARY_KEYS = ("seed", "agvs", "estimator_params")
#: Seconds to wait for ``--scheduler`` to answer.
CONNECT_TIMEOUT_S = 10

Outcome = dict[str, Any]


class SweepError(Exception):
    """The sweep cannot be run as asked (a scheduler that does not answer, a bad worker count)."""


def summary_scalars(summary: dict[str, Any]) -> dict[str, Any]:
    """Every scalar of a run's summary, a nested mapping of scalars flattened by dotted name.

    >>> summary_scalars({"seed": 1, "policy": "static", "tasks": {"total": 3, "failed": 0},
    ...                  "mean_lead_time_s": None, "agvs": {"AGV1": {"soc": 0.5}}})
    {'policy': 'static', 'tasks.total': 3, 'tasks.failed': 0, 'mean_lead_time_s': None}
    """
    out: dict[str, Any] = {}
    for key, value in summary.items():
        if key in SKIPPED_SUMMARY_KEYS:
            continue
        if isinstance(value, dict):
            if all(_is_scalar(v) for v in value.values()):
                out.update((f"{key}.{sub}", v) for sub, v in value.items())
        elif _is_scalar(value):
            out[key] = value
    return out


def _is_scalar(value: Any) -> bool:
    return value is None or isinstance(value, (bool, int, float, str))


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def failed_outcome(spec: RunSpec, err: BaseException, wall_s: float = float("nan")) -> Outcome:
    """The outcome of a run that raised ``err`` (its values empty)."""
    return {"run_id": spec.run_id, "seed": spec.seed, "version": spec.version, "values": {}, "wall_s": wall_s,
            "status": "failed", "error": _one_line(err)}


def run_task(spec: RunSpec) -> Outcome:
    """Run one simulation (on a worker, or here) and return its outcome; never raises for a bad run.

    ``wall_s`` is the wall time of parsing the scenario and running the model, on the
    process that ran it.
    """
    from agvfleet.model import FleetModel
    from agvfleet.scenario import parse_scenario

    start = time.perf_counter()
    try:
        if spec.version != __version__:
            raise RuntimeError(f"this worker has agvfleet {__version__}, the sweep was made with {spec.version}")
        summary = FleetModel(parse_scenario(spec.scenario, spec.source)).run(progress=False).summary
    except Exception as err:  # noqa: BLE001 - a failing run is recorded and the sweep goes on
        return failed_outcome(spec, err, time.perf_counter() - start)
    return {"run_id": spec.run_id, "seed": spec.seed, "version": spec.version, "values": summary_scalars(summary),
            "wall_s": time.perf_counter() - start, "status": "ok", "error": ""}


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def execute(runs: Sequence[RunSpec], scheduler: Any = None, workers: int | None = None,
            on_result: Callable[[RunSpec, Outcome], None] | None = None) -> dict[str, Outcome]:
    """Run every spec; return ``{run_id: outcome}``. See the module docstring for ``scheduler``.

    ``workers``: the embedded cluster's size (default one per core); 0 means serial.
    """
    on_result = on_result or (lambda spec, outcome: None)
    if workers is not None and (not is_whole(workers) or workers < 0):
        raise SweepError(f"workers must be a whole number >= 0, got {workers!r}")
    if scheduler == "serial" or (workers == 0 and scheduler is None):
        return _serial(runs, on_result)
    if workers is not None and scheduler is not None:
        raise SweepError("workers sizes the embedded cluster; an existing scheduler has its own workers")
    if not runs:
        return {}
    with _client(scheduler, workers) as client:
        return _on_dask(client, runs, on_result)


def _serial(runs: Sequence[RunSpec], on_result: Callable[[RunSpec, Outcome], None]) -> dict[str, Outcome]:
    outcomes = {}
    for spec in runs:
        outcomes[spec.run_id] = outcome = run_task(spec)
        on_result(spec, outcome)
    return outcomes


def _on_dask(client: Any, runs: Sequence[RunSpec], on_result: Callable[[RunSpec, Outcome], None]
             ) -> dict[str, Outcome]:
    from distributed import as_completed

    # pure=False: every run is its own task (no result shared with another client's task);
    # a task lost with its worker is re-run by the scheduler (allowed-failures)
    futures = client.map(run_task, list(runs), pure=False)
    spec_of = {future.key: spec for future, spec in zip(futures, runs)}
    outcomes = {}
    try:
        for future, result in as_completed(futures, loop=client.loop, with_results=True, raise_errors=False):
            spec = spec_of[future.key]
            if isinstance(result, BaseException):  # KilledWorker, a worker that cannot import agvfleet, ...
                result = failed_outcome(spec, result)
            outcomes[spec.run_id] = result
            on_result(spec, result)
            future.release()
    finally:
        client.cancel([f for f in futures if not f.done()])
    return outcomes


@contextlib.contextmanager
def _client(scheduler: Any, workers: int | None) -> Iterator[Any]:
    """A Dask client on an embedded cluster, on a scheduler address, or the given client."""
    from distributed import Client, LocalCluster

    if scheduler is None:
        # no dashboard; the scheduler's HTTP server (health, metrics) on a free loopback port, not 8787
        with LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                          host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR,
                          scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"}) as cluster, \
                Client(cluster, set_as_default=False) as client:
            yield client
    elif isinstance(scheduler, str):
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError, ValueError, TypeError) as err:
            raise SweepError(f"--scheduler {scheduler}: no Dask scheduler answers there ({_one_line(err)})") from None
        with client:
            yield client
    else:
        yield scheduler
