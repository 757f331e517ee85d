"""Where a thread's wall time went between ticks of its loop: running, waiting for a CPU, or asleep.

Linux keeps, per thread, the time it ran on a CPU (its CPU-time clock) and the time it spent runnable but
waiting for one (``/proc/thread-self/schedstat``: ns on a CPU, ns on a run queue, time slices). Between two ticks
of a control loop the rest of the wall time the thread slept: in its executor's wait, or blocked (the GIL, a
lock, an input that came late). Over the ticks since the loop was last on time, what went past the loop's usual
share of each (its own work, waiting for a CPU behind other threads, sleeping) says whose the lateness was.
"""
from __future__ import annotations

import os
import threading
import time
import weakref
from dataclasses import dataclass
from typing import NamedTuple

SCHEDSTAT = "/proc/thread-self/schedstat"
CAUSES = ("running", "cpu_wait", "asleep", "unknown")
CAUSE_TEXT = {"running": "running", "cpu_wait": "waiting for a CPU", "asleep": "asleep", "unknown": "unmeasured"}


def causes_text(causes: dict | None) -> str:
    """``"2 waiting for a CPU, 1 asleep"`` for the nonzero counts of ``causes`` (cause -> misses); "" if none."""
    return ", ".join(f"{n} {CAUSE_TEXT[k]}" for k, n in (causes or {}).items() if n)


class Sample(NamedTuple):
    """A thread's clocks at one moment [s]: monotonic wall time, its CPU time, its time waiting for a CPU."""

    wall: float
    running: float
    cpu_wait: float


@dataclass(frozen=True)
class Interval:
    """What a thread did between two :class:`Sample` s [s]: ``wall`` = ``running`` + ``cpu_wait`` + ``asleep``."""

    wall: float
    running: float
    cpu_wait: float

    @classmethod
    def between(cls, a: Sample, b: Sample) -> Interval:
        return cls(b.wall - a.wall, b.running - a.running, b.cpu_wait - a.cpu_wait)

    @property
    def asleep(self) -> float:
        """The wall time [s] in which the thread neither ran nor waited for a CPU."""
        return max(0.0, self.wall - self.running - self.cpu_wait)

    def cause(self, period: float, ticks: int = 1, usual: Interval | None = None) -> str:
        """What took this span of ``ticks`` periods [s] past them the most, against the ``usual`` interval of an
        on-time tick (None: no work, no wait): its own work beyond the usual, waiting for a CPU beyond the
        usual, or sleeping beyond the rest of the periods. The three excesses sum to the lateness built up."""
        r, q = (usual.running, usual.cpu_wait) if usual is not None else (0.0, 0.0)
        excess = {"running": self.running - ticks * r, "cpu_wait": self.cpu_wait - ticks * q,
                  "asleep": self.asleep - ticks * max(0.0, period - r - q)}
        return max(("running", "cpu_wait", "asleep"), key=excess.__getitem__)

    def text(self) -> str:
        return (f"{self.wall * 1e3:.1f} ms = running {self.running * 1e3:.1f} + waiting for a CPU "
                f"{self.cpu_wait * 1e3:.1f} + asleep {self.asleep * 1e3:.1f}")


class ThreadSchedule:
    """:meth:`sample` gives the calling thread's :class:`Sample` (None where Linux keeps no schedstat)."""

    def __init__(self, path: str = SCHEDSTAT):
        self.path = path
        self._fd: int | None = None
        self._tid: int | None = None
        self._close = None
        self.available = os.path.exists(path)
        self.thread_changed = False  # the last sample was the first of another thread than the one before

    def _open(self) -> bool:
        self.close()
        try:
            fd = os.open(self.path, os.O_RDONLY)  # the file describes the thread that opened it
        except OSError:
            return False
        self._fd, self._tid = fd, threading.get_native_id()
        self._close = weakref.finalize(self, os.close, fd)
        return True

    def sample(self) -> Sample | None:
        if not self.available:
            return None
        changed = threading.get_native_id() != self._tid
        for _ in range(2):  # a read that fails is tried once more on a new file before giving up
            if (changed or self._fd is None) and not self._open():
                break
            try:  # the CPU time from the thread's clock: schedstat's first field lags by up to a scheduler tick
                queued = int(os.pread(self._fd, 128, 0).split()[1])
                self.thread_changed = changed
                return Sample(time.monotonic(), time.thread_time(), queued * 1e-9)
            except (OSError, ValueError, IndexError):
                changed = True
        self.available = False
        self.close()
        return None

    def close(self) -> None:
        if self._close is not None:
            self._close()
        self._fd, self._tid, self._close = None, None, None
