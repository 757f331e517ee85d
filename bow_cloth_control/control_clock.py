"""The control loop's clock: a periodic tick's deadline misses, and a sim-time node that gets no ``/clock``.

Against the physical robot every node runs on the wall clock (``use_sim_time:=false``) and the 100 Hz loop
must keep its deadlines; against the fake BOW on its sim clock the same counts are in sim time.
"""
from __future__ import annotations

import math

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from bow_cloth_control.thread_schedule import CAUSES, Interval, Sample, ThreadSchedule

DEADLINE = 0.010  # [s] a tick more than this past its due time misses its deadline
# a tick this close before a grid point is on it: wall-clock seconds since 1970 in a double resolve ~0.24 us,
# and on-time ticks land within that of their point, where the floor could take the point before (10 ms "late")
ON_GRID = 1e-6  # [s]
NO_CLOCK_AFTER = 2.0  # [s] of wall time without /clock before a sim-time node says so


class TickDeadlines:
    """Deadline misses of a tick due every ``period`` [s] on a grid anchored at the first tick.

    A tick's lateness is its time past its grid point; a grid point with no tick at all (the timer skipped it,
    as rcl timers do when they fall a period behind) is a miss too, late by at least a period.

    With ``schedule`` (on the wall clock: :class:`ThreadSchedule` of the thread that ticks), each miss is put down
    to what the ticking thread did since its last on-time tick, beyond what an on-time tick's interval usually
    holds: it ran (its own work), waited for a CPU (other threads had the cores) or slept (blocked, or its input
    came late); ``unknown`` where that was not measured. The longest such span is kept.
    """

    def __init__(self, period: float, deadline: float = DEADLINE, schedule: ThreadSchedule | None = None):
        self.period, self.deadline = period, deadline
        self.t0: float | None = None
        self.n = 0  # grid index of the last tick
        self.misses = 0
        self.worst = 0.0  # [s] largest lateness seen
        self.schedule = schedule
        self.causes = dict.fromkeys(CAUSES, 0)  # misses by what the thread did in their span
        self.worst_miss: Interval | None = None  # the longest span that ended in a miss
        self.usual: Interval | None = None  # an on-time tick's interval, a running average
        self._last: Sample | None = None  # the thread's clocks at the last tick ...
        self._good: tuple[Sample, int] | None = None  # ... and at the last on-time one, with the grid index

    def tick(self, now: float) -> float:
        """Count the tick at time ``now`` [s]; returns its lateness [s]."""
        sample = self.schedule.sample() if self.schedule is not None else None
        if sample is None or self.schedule.thread_changed:  # not comparable with what came before
            self._last = self._good = None
        misses, n_before = self.misses, self.n
        late = self._count(now)
        if self.n == 0:  # a new grid (the first tick, or time went back): nothing before it compares
            self._last = self._good = None
        if self.schedule is not None and self.misses > misses:
            cause = "unknown"
            if sample is not None and self._good is not None:
                span = Interval.between(self._good[0], sample)
                cause = span.cause(self.period, self.n - self._good[1], self.usual)
                if self.worst_miss is None or span.wall > self.worst_miss.wall:
                    self.worst_miss = span
            self.causes[cause] += self.misses - misses
        if sample is not None:
            if late <= 0.5 * self.deadline and (self.n > n_before or self.n == 0):  # on time: a span starts here
                if self._last is not None and self.n == n_before + 1:
                    self._learn(Interval.between(self._last, sample))
                self._good = (sample, self.n)
            self._last = sample
        return late

    def _learn(self, interval: Interval) -> None:
        """Fold an on-time tick's interval into :attr:`usual` (a running average over ~20 ticks)."""
        u, a = self.usual, 0.05
        self.usual = interval if u is None else Interval(
            (1 - a) * u.wall + a * interval.wall, (1 - a) * u.running + a * interval.running,
            (1 - a) * u.cpu_wait + a * interval.cpu_wait)

    def _count(self, now: float) -> float:
        if self.t0 is None or now < self.t0 + self.n * self.period - ON_GRID:  # the first tick, or time went back
            self.t0, self.n = now, 0
            return 0.0
        expected = self.t0 + (self.n + 1) * self.period
        if now < expected - ON_GRID:  # the anchor was a late tick: the grid is earlier (the anchor only moves back)
            self.t0 -= expected - now
            self.n += 1
            return 0.0
        n = max(self.n + 1, int(math.floor((now - self.t0 + ON_GRID) / self.period)))
        late = max(0.0, now - (self.t0 + n * self.period))
        if n > self.n + 1:  # grid points without a tick: each a miss, the first the latest
            self.misses += n - self.n - 1
            self.worst = max(self.worst, now - expected)
        self.n = n
        self.worst = max(self.worst, late)
        if late > self.deadline:
            self.misses += 1
        return late

    def values(self) -> dict:
        """The counts for a ``/diagnostics`` status."""
        out = {"deadline_misses": self.misses, "worst_lateness_ms": f"{self.worst * 1e3:.2f}"}
        if self.schedule is not None:
            out.update({f"misses_{k}": v for k, v in self.causes.items()},
                       worst_miss_interval=self.worst_miss.text() if self.worst_miss else "")
        return out


def loop_deadlines(node: Node, period: float) -> TickDeadlines:
    """The deadlines of ``node``'s loop ticking every ``period`` [s]; on the wall clock with its misses put down
    to their causes (in sim time the wall time between ticks says nothing of a tick's lateness)."""
    wall = not node.get_parameter("use_sim_time").value
    return TickDeadlines(period, schedule=ThreadSchedule() if wall else None)


class ClockWatch:
    """With ``use_sim_time`` true, says (ERROR, then every 10 s) when no ``/clock`` has arrived ``limit`` [s] of
    wall time after start: the node's sim-time timers then never fire and it commands nothing, and it must not
    wait silently. ``missing`` is true while it says so."""

    def __init__(self, node: Node, limit: float = NO_CLOCK_AFTER):
        self.node, self.limit, self._said = node, limit, False
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._start = self._steady.now()
        self._timer = None
        if node.get_parameter("use_sim_time").value:
            self._timer = node.create_timer(0.25, self._check, clock=self._steady)

    @property
    def missing(self) -> bool:
        return self._said and self.node.get_clock().now().nanoseconds == 0

    def _check(self) -> None:
        if self.node.get_clock().now().nanoseconds > 0:  # the clock runs: nothing more to watch
            self.node.destroy_timer(self._timer)
            return
        waited = (self._steady.now() - self._start).nanoseconds * 1e-9
        if waited >= self.limit:
            self._said = True
            self.node.get_logger().error(
                f"use_sim_time is true but no /clock has arrived for {waited:.1f} s: commanding nothing (against "
                "the robot or a wall-clock fake BOW, run with use_sim_time:=false)", throttle_duration_sec=10.0)
