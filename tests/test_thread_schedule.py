"""Where a loop thread's time went between ticks, against what the test made it do (spin, sleep, or share one CPU
with a spinning process), and the deadline misses put down to those causes, in the counts and in a node."""
from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
from conftest import spin_until
from rclpy.node import Node
from rclpy.parameter import Parameter

from bow_cloth_control.control_clock import TickDeadlines, loop_deadlines
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.task_controller_node import TaskControllerNode
from bow_cloth_control.thread_schedule import Interval, ThreadSchedule, causes_text

PERIOD = 0.01
needs_schedstat = pytest.mark.skipif(not ThreadSchedule().available, reason="no per-thread schedstat")


def _spin(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


@needs_schedstat
def test_a_spinning_thread_runs_and_a_sleeping_one_sleeps():
    s = ThreadSchedule()
    assert s.interval() is None  # the first sample has nothing before it
    _spin(0.04)
    busy = s.interval()
    time.sleep(0.04)
    idle = s.interval()
    # spinning, the thread either ran or (the other worker on the cores) waited for a CPU: it never slept
    assert busy.wall >= 0.04 and busy.running >= 0.01 and busy.asleep <= 0.003, busy
    assert busy.running + busy.cpu_wait == pytest.approx(busy.wall, abs=0.003)
    assert idle.wall >= 0.04 and idle.asleep >= 0.035 and idle.running <= 0.003, idle


@needs_schedstat
def test_sharing_one_cpu_with_a_spinning_process_is_waiting_for_it():
    cpu = min(os.sched_getaffinity(0))
    mask = os.sched_getaffinity(0)
    hog = subprocess.Popen([sys.executable, "-c", "print('go', flush=True)\nwhile True: pass"],
                           stdout=subprocess.PIPE, text=True)
    try:
        os.sched_setaffinity(hog.pid, {cpu})
        assert hog.stdout.readline().strip() == "go"
        os.sched_setaffinity(0, {cpu})  # this thread only
        s = ThreadSchedule()
        s.interval()
        _spin(0.3)
        shared = s.interval()
    finally:
        os.sched_setaffinity(0, mask)
        hog.kill()
        hog.wait()
    # the scheduler shares the CPU between the two: a good part of the spin is spent waiting for it
    assert shared.cpu_wait >= 0.05 and shared.running >= 0.05, shared
    assert shared.running + shared.cpu_wait == pytest.approx(shared.wall, abs=0.005)
    assert shared.cause(PERIOD) in ("running", "cpu_wait")


def test_an_interval_is_put_down_to_what_went_past_its_period():
    assert Interval(0.025, 0.014, 0.001).cause(PERIOD) == "running"
    assert Interval(0.025, 0.001, 0.014).cause(PERIOD) == "cpu_wait"
    assert Interval(0.025, 0.001, 0.001).cause(PERIOD) == "asleep"  # 23 ms asleep: 13 past the period
    assert Interval(0.022, 0.008, 0.0).cause(PERIOD) == "running"  # 14 ms asleep is 4 past the period: less
    assert Interval(0.025, 0.001, 0.001).asleep == pytest.approx(0.023)
    assert "waiting for a CPU 14.0" in Interval(0.025, 0.001, 0.014).text()


class _Scripted:
    """A schedule whose intervals the test sets."""
    available = True

    def __init__(self):
        self.next = None

    def interval(self):
        return self.next


def test_misses_are_counted_by_the_cause_of_their_interval():
    s = _Scripted()
    d = TickDeadlines(PERIOD, schedule=s)
    on_time = Interval(PERIOD, 0.0005, 0.0)
    # (tick time, its interval): the grid point of 0.03 passed unticked (running), then those of 0.06 and 0.07
    # (asleep); the ticks on 0.05 and 0.09 are on time again
    ticks = [(0.0, on_time), (0.01, on_time), (0.02, on_time), (0.045, Interval(0.025, 0.014, 0.001)),
             (0.05, on_time), (0.085, Interval(0.035, 0.001, 0.001)), (0.09, on_time)]
    for t, interval in ticks:
        s.next = interval
        d.tick(t)
    assert d.misses == 3 and d.causes == {"running": 1, "cpu_wait": 0, "asleep": 2}
    v = d.values()
    assert (v["misses_running"], v["misses_cpu_wait"], v["misses_asleep"]) == (1, 0, 2)
    assert v["worst_miss_interval"].startswith("35.0 ms")
    assert causes_text(d.causes) == "1 running, 2 asleep"
    assert "misses_running" not in TickDeadlines(PERIOD).values()  # without a schedule: no causes


def _node(ros_context, sim_time: bool):
    return Node("clock_probe", context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=sim_time)])


def test_only_a_wall_clock_loop_measures_its_thread(ros_context):
    for sim_time in (True, False):
        node = _node(ros_context, sim_time)
        try:
            assert (loop_deadlines(node, PERIOD).schedule is None) == sim_time
        finally:
            node.destroy_node()


@needs_schedstat
@pytest.mark.parametrize("hold,causes", [(_spin, ("running", "cpu_wait")), (time.sleep, ("asleep",))])
def test_a_wall_clock_task_controller_puts_its_misses_down_to_what_held_it(ros_context, hold, causes):
    """A callback of another node in the task controller's executor holds the thread 40 ms every 0.2 s, spinning
    or sleeping: each hold makes the task controller's next tick miss 3-4 grid points, and those misses go to
    what the thread did meanwhile (spinning: ran, or, on a loaded machine, waited for a CPU to run on)."""
    ex = LeanExecutor(context=ros_context)
    node = TaskControllerNode(context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=False)])
    other = Node("holder", context=ros_context)
    holds = []
    other.create_timer(0.2, lambda: (hold(0.04), holds.append(1)))
    for n in (node, other):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: len(holds) >= 6, 5.0)
        d = node.deadlines
        # the last hold's late tick may be still to come
        assert sum(d.causes[c] for c in causes) >= 2 * (len(holds) - 1), d.values()
        if causes == ("asleep",):
            assert d.causes["running"] <= 1, d.values()
        else:
            assert d.causes["asleep"] <= 1, d.values()
    finally:
        for n in (node, other):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
