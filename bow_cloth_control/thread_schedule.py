"""Where a thread's wall time went between two of its ticks: running, waiting for a CPU, or asleep.

Linux keeps, per thread, the time it ran on a CPU (its CPU-time clock) and the time it spent runnable but
waiting for one (``/proc/thread-self/schedstat``: ns on a CPU, ns on a run queue, time slices). Between two ticks
of a control loop the rest of the wall time the thread slept: in its executor's wait, or blocked (the GIL, a
lock, an input that came late). A late tick's interval then says whose the lateness was: the loop's own work
(running), the other threads sharing the cores (waiting for a CPU), or something it waited on (asleep).
"""
from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass

SCHEDSTAT = "/proc/thread-self/schedstat"
CAUSES = ("running", "cpu_wait", "asleep")
CAUSE_TEXT = {"running": "running", "cpu_wait": "waiting for a CPU", "asleep": "asleep"}


def causes_text(causes: dict | None) -> str:
    """``"2 waiting for a CPU, 1 asleep"`` for the nonzero counts of ``causes`` (cause -> misses); "" if none."""
    return ", ".join(f"{n} {CAUSE_TEXT[k]}" for k, n in (causes or {}).items() if n)


@dataclass(frozen=True)
class Interval:
    """One interval between two ticks of the same thread [s]: ``wall`` = ``running`` + ``cpu_wait`` + ``asleep``."""

    wall: float
    running: float
    cpu_wait: float

    @property
    def asleep(self) -> float:
        return max(0.0, self.wall - self.running - self.cpu_wait)

    def cause(self, period: float) -> str:
        """What took the interval past one ``period`` [s] the most: its own work, waiting for a CPU, or sleeping
        (an on-time tick sleeps most of its period, so sleep counts only beyond it)."""
        excess = {"running": self.running, "cpu_wait": self.cpu_wait, "asleep": self.asleep - period}
        return max(CAUSES, key=excess.__getitem__)

    def text(self) -> str:
        return (f"{self.wall * 1e3:.1f} ms = running {self.running * 1e3:.1f} + waiting for a CPU "
                f"{self.cpu_wait * 1e3:.1f} + asleep {self.asleep * 1e3:.1f}")


class ThreadSchedule:
    """The calling thread's (monotonic wall, on-CPU, run-queue) times; :meth:`interval` gives the interval since the
    last call from the same thread (None at the first, after a change of thread, or where Linux keeps no
    schedstat)."""

    def __init__(self, path: str = SCHEDSTAT):
        self.path = path
        self._fd: int | None = None
        self._tid: int | None = None
        self._last: tuple[float, int, int] | None = None
        self.available = os.path.exists(path)

    def _sample(self) -> tuple[float, int, int] | None:
        tid = threading.get_native_id()
        if tid != self._tid:  # the file describes the thread that opened it
            self.close()
            try:
                self._fd = os.open(self.path, os.O_RDONLY)
            except OSError:
                self.available = False
                return None
            self._tid, self._last = tid, None
        try:  # the CPU time from the thread's clock: schedstat's first field lags by up to a scheduler tick
            queued = int(os.pread(self._fd, 128, 0).split()[1])
            return time.monotonic(), time.thread_time_ns(), queued
        except (OSError, ValueError, IndexError):
            self.available = False
            return None

    def interval(self) -> Interval | None:
        if not self.available:
            return None
        now = self._sample()
        last, self._last = self._last, now
        if now is None or last is None:
            return None
        return Interval(now[0] - last[0], (now[1] - last[1]) * 1e-9, (now[2] - last[2]) * 1e-9)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
