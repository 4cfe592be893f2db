"""Shared fixtures: a Dask cluster of separate processes (a scheduler and two workers on 127.0.0.1).

Tests that use it are marked ``xdist_group("dask-cluster")``; ``make test`` runs pytest-xdist
with ``--dist loadgroup``, so they run on one xdist worker and share one cluster.

The floor, scenario and run builders shared by the test modules are plain functions in
``tests/builders.py`` (``from builders import ...``), beside ``tests/fleet_checks.py``; the
fixture ``paper_map`` here is the built-in paper-map floor, one per test module.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def _start(args: list[str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as handle:  # the child keeps its own copy of the descriptor
        return subprocess.Popen([sys.executable, "-m", *args], stdout=subprocess.DEVNULL, stderr=handle,
                                start_new_session=True, cwd=log.parent)


def _address(address_file: Path, scheduler: subprocess.Popen, timeout_s: float = 60.0) -> str:
    """The scheduler's address, once it has written its scheduler file."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert scheduler.poll() is None, (address_file.parent / "scheduler.log").read_text()
        try:
            return json.loads(address_file.read_text())["address"]
        except (OSError, ValueError, KeyError):  # not there yet, or half written
            time.sleep(0.1)
    raise TimeoutError(f"no scheduler file {address_file} after {timeout_s} s")


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)  # the process group it started (a worker's nanny and worker)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=15)


@pytest.fixture(scope="module")
def paper_map():
    """The built-in ``paper-map`` floor (a :class:`agvfleet.floor.ShopFloor`), one per test module."""
    from agvfleet.floor import ShopFloor

    return ShopFloor.builtin("paper-map")


@pytest.fixture(scope="session")
def separate_cluster(tmp_path_factory):
    """A Dask scheduler and two workers, each its own process on 127.0.0.1 (as on other hosts);
    yields (address, client). Each process is stopped with its process group at the end."""
    from distributed import Client

    folder = tmp_path_factory.mktemp("cluster")
    address_file = folder / "scheduler.json"
    procs = [_start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                     "--scheduler-file", str(address_file)], folder / "scheduler.log")]
    client = None
    try:
        address = _address(address_file, procs[0])
        for name in ("w1", "w2"):
            procs.append(_start(["distributed.cli.dask_worker", address, "--nthreads", "1", "--name", name,
                                 "--host", "127.0.0.1", "--no-dashboard"], folder / f"{name}.log"))
        client = Client(address, set_as_default=False)
        client.wait_for_workers(2, timeout=60)
        yield address, client
    finally:
        if client is not None:
            client.close()
        for proc in reversed(procs):
            _stop(proc)


@pytest.fixture
def cluster_address(separate_cluster) -> str:
    """The separate cluster's address, with both workers up (a test may have killed one: its
    nanny restarts it)."""
    address, client = separate_cluster
    client.wait_for_workers(2, timeout=60)
    return address
