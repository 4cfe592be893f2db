"""Ending a run early and cleanly: SIGINT / SIGTERM stop the simulation at the current event.

A signal handler only sets a flag (:class:`StopFlag`); the model's clock
(:class:`StoppableEnvironment`, a ``simpy.Environment``) looks at it before every event and
stops there, so the run ends between two events with every record consistent, and the
files up to that time are written as usual (``summary.json`` says ``"complete": false``).

>>> flag = StopFlag()
>>> env = StoppableEnvironment(flag)
>>> _ = env.timeout(5.0)
>>> flag.request(15)
>>> env.run(until=10.0)
>>> env.now, flag.signal_name
(0, 'SIGTERM')
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator

import simpy
from simpy.core import StopSimulation

__all__ = ["StopFlag", "StoppableEnvironment", "stop_on_signals"]


class StopFlag:
    """Set (by a signal handler, or by hand) to ask a run to stop at the next event."""

    def __init__(self) -> None:
        self.requested = False
        self.signum: int | None = None

    def request(self, signum: int | None = None) -> None:
        """Ask the run to stop (``signum``: the signal that asked, if any)."""
        self.requested = True
        if self.signum is None:
            self.signum = signum

    @property
    def signal_name(self) -> str | None:
        """``"SIGINT"``, ``"SIGTERM"``, ... (None: not asked by a signal)."""
        return None if self.signum is None else signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """The shell's code for a process ended by the signal: 128 + its number (SIGINT 130, SIGTERM 143)."""
        return 128 + (self.signum or 0) if self.signum is not None else 1


class StoppableEnvironment(simpy.Environment):
    """A simpy clock that stops before its next event once ``flag.requested`` is set:
    :meth:`run` returns (the clock stays at the last event processed)."""

    def __init__(self, flag: StopFlag | None = None, initial_time: float = 0):
        super().__init__(initial_time)
        self.stop_flag = flag if flag is not None else StopFlag()

    def step(self) -> None:
        if self.stop_flag.requested:
            raise StopSimulation(None)
        super().step()

    @property
    def stopped(self) -> bool:
        """True once a stop was asked."""
        return self.stop_flag.requested


@contextlib.contextmanager
def stop_on_signals(flag: StopFlag, signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[StopFlag]:
    """While inside, the first SIGINT / SIGTERM sets ``flag`` (a second one acts as usual:
    SIGINT raises KeyboardInterrupt, SIGTERM ends the process); the old handlers come back
    on leaving. Outside the main thread nothing is installed (Python allows handlers there only)."""
    if threading.current_thread() is not threading.main_thread():  # handlers can be set in the main thread only
        yield flag
        return
    previous = {sig: signal.getsignal(sig) for sig in signals}

    def handler(signum, _frame) -> None:
        flag.request(signum)
        for sig in signals:  # a second signal is not ignored
            signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)

    for sig in signals:
        signal.signal(sig, handler)
    try:
        yield flag
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
