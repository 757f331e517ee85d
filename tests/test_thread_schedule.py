"""Where a loop thread's time went between ticks, against what the test made it do (spin, sleep, or share one CPU
with a spinning process), and the deadline misses put down to those causes, in the counts and in a node."""
from __future__ import annotations

import os
import select
import subprocess
import sys
import time

import pytest
from conftest import spin_until
from rclpy.node import Node
from rclpy.parameter import Parameter

from bow_cloth_bringup.cotransport import control_deadlines, misses_line
from bow_cloth_bringup.rehearsal import _misses_since
from bow_cloth_control.control_clock import TickDeadlines, loop_deadlines
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.task_controller_node import TaskControllerNode
from bow_cloth_control.thread_schedule import CAUSES, Interval, Sample, ThreadSchedule, causes_text

PERIOD = 0.01
needs_schedstat = pytest.mark.skipif(not ThreadSchedule().available, reason="no per-thread schedstat")


def _spin(seconds: float) -> None:
    """Run ``seconds`` of this thread's own CPU time (whatever the wall time it takes on a loaded machine)."""
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def _interval(schedule: ThreadSchedule, hold, seconds: float) -> Interval:
    a = schedule.sample()
    hold(seconds)
    return Interval.between(a, schedule.sample())


@needs_schedstat
def test_a_spinning_thread_runs_and_a_sleeping_one_sleeps():
    s = ThreadSchedule()
    busy = _interval(s, _spin, 0.04)
    idle = _interval(s, time.sleep, 0.04)
    # spinning, the thread ran its 40 ms and otherwise waited for a CPU (the other worker on the cores)
    assert busy.running == pytest.approx(0.04, abs=0.002), busy
    assert busy.asleep <= 0.1 * busy.wall + 0.003, busy
    assert idle.wall >= 0.04 and idle.running <= 0.003, idle
    assert idle.asleep >= 0.9 * idle.wall - 0.003 - idle.cpu_wait, idle


def _line_within(stream, seconds: float) -> str:
    ready, _, _ = select.select([stream], [], [], seconds)
    return stream.readline().strip() if ready else ""


@needs_schedstat
def test_sharing_one_cpu_with_a_spinning_process_is_waiting_for_it():
    cpu, mask = min(os.sched_getaffinity(0)), os.sched_getaffinity(0)
    hog = subprocess.Popen([sys.executable, "-c", "print('go', flush=True)\nwhile True: pass"],
                           stdout=subprocess.PIPE, text=True)
    try:
        os.sched_setaffinity(hog.pid, {cpu})
        assert _line_within(hog.stdout, 10.0) == "go"
        os.sched_setaffinity(0, {cpu})  # this thread only
        shared = _interval(ThreadSchedule(), _spin, 0.05)
    finally:
        os.sched_setaffinity(0, mask)
        hog.kill()
        hog.wait()
    # the scheduler shares the CPU between the two at equal priority: about as long waiting as running
    assert shared.running == pytest.approx(0.05, abs=0.002), shared
    assert shared.cpu_wait >= 0.02, shared
    assert shared.cause(PERIOD, 1) != "asleep"  # it never slept: ran or waited, about as long each


def test_a_span_is_put_down_to_what_went_past_its_usual_share():
    usual = Interval(PERIOD, 0.003, 0.0005)  # an on-time tick: 3 ms of work, 0.5 ms waiting, asleep the rest
    assert Interval(0.025, 0.014, 0.001).cause(PERIOD, 1, usual) == "running"
    assert Interval(0.025, 0.003, 0.014).cause(PERIOD, 1, usual) == "cpu_wait"
    assert Interval(0.025, 0.003, 0.001).cause(PERIOD, 1, usual) == "asleep"  # 21 ms asleep: 14.5 past usual
    # a span of two periods, the first tick late and the second later: the usual work twice is not an excess
    assert Interval(0.0315, 0.007, 0.001).cause(PERIOD, 2, usual) == "asleep"
    assert Interval(0.0315, 0.007, 0.001).cause(PERIOD, 2) == "running"  # without the usual share: wrongly
    assert Interval(0.025, 0.001, 0.001).asleep == pytest.approx(0.023)
    assert "waiting for a CPU 14.0" in Interval(0.025, 0.001, 0.014).text()


class _Scripted:
    """A schedule whose samples the test sets: cumulative (wall, running, cpu_wait) [s]."""
    available, thread_changed = True, False

    def __init__(self):
        self.next = None

    def sample(self):
        return self.next


def test_misses_are_counted_by_what_went_past_the_usual_since_the_last_on_time_tick():
    s = _Scripted()
    d = TickDeadlines(PERIOD, schedule=s)
    clocks = [0.0, 0.0, 0.0]  # wall, running, cpu_wait [s]

    def tick(t, running, cpu_wait):
        """A tick at ``t`` after ``running`` of work and ``cpu_wait`` of waiting since the last one."""
        clocks[:] = [t, clocks[1] + running, clocks[2] + cpu_wait]
        s.next = Sample(*clocks)
        d.tick(t)

    for k in range(30):  # on time: 2 ms of work a tick
        tick(k * PERIOD, 0.002, 0.0)
    assert d.usual.running == pytest.approx(0.002) and d.causes == dict.fromkeys(CAUSES, 0)
    tick(0.3168, 0.016, 0.0)  # 14 ms more work: the grid point of 0.30 passed unticked
    tick(0.321, 0.002, 0.0)  # on time again at 0.32
    tick(0.354, 0.002, 0.026)  # 26 ms waiting for a CPU: 0.33 and 0.34 unticked
    tick(0.36, 0.002, 0.0)
    s.next = None  # not measured (no schedstat any more, or another thread)
    d.tick(0.395)  # 0.37 and 0.38 unticked, nothing to put them down to
    assert d.misses == 5, d.misses
    assert d.causes == {"running": 1, "cpu_wait": 2, "asleep": 0, "unknown": 2}, d.causes
    v = d.values()
    assert (v["misses_running"], v["misses_cpu_wait"], v["misses_asleep"], v["misses_unknown"]) == (1, 2, 0, 2)
    assert v["worst_miss_interval"].startswith("33.0 ms")  # the span from 0.321 to 0.354
    assert causes_text(d.causes) == "1 running, 2 waiting for a CPU, 2 unmeasured"
    assert "misses_running" not in TickDeadlines(PERIOD).values()  # without a schedule: no causes


def test_a_late_tick_before_the_miss_is_part_of_its_span():
    """A tick 8 ms late (no miss), then one that passes a grid point unticked, each after the usual work: the
    lateness built up asleep (an input that came late), not in the loop's own work."""
    s = _Scripted()
    d = TickDeadlines(PERIOD, schedule=s)
    for k in range(30):
        s.next = Sample(k * PERIOD, 0.003 * k, 0.0)
        d.tick(k * PERIOD)
    s.next = Sample(0.308, 0.003 * 30, 0.0)
    d.tick(0.308)
    s.next = Sample(0.3205, 0.003 * 31, 0.0)  # 11.5 ms after the last: 3 of work, 8.5 asleep, 10.5 ms late
    d.tick(0.3205)
    assert d.misses == 1 and d.causes["asleep"] == 1, d.causes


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


def _status(misses, **causes):
    values = {"deadline_misses": str(misses), "worst_lateness_ms": "12.00",
              **{f"misses_{k}": str(causes.get(k, 0)) for k in CAUSES}}
    if causes:
        values["worst_miss_interval"] = "25.0 ms = running 14.0 + waiting for a CPU 1.0 + asleep 10.0"
    return (0, "", values)


def test_the_summary_sums_the_loops_causes_and_the_rehearsal_counts_them_since_its_start():
    start = control_deadlines({"task_controller: task controller": _status(2, asleep=2),
                               "wholebody_qp: whole-body QP": _status(0)})
    end = control_deadlines({"task_controller: task controller": _status(3, asleep=2, running=1),
                             "wholebody_qp: whole-body QP": _status(4, cpu_wait=3, unknown=1)})
    assert end["control_deadline_misses"] == 7
    assert end["control_deadline_misses_by_cause"] == {"running": 1, "cpu_wait": 3, "asleep": 2, "unknown": 1}
    assert set(end["control_worst_miss_interval"]) == {"task_controller", "wholebody_qp"}
    window = _misses_since(start, end)
    assert window["control_deadline_misses"] == 5 and window["control_deadline_misses_start_up"] == 2
    assert window["control_deadline_misses_by_loop"] == {"task_controller": 1, "wholebody_qp": 4}
    assert window["control_deadline_misses_by_cause"] == {"running": 1, "cpu_wait": 3, "asleep": 0, "unknown": 1}
    assert misses_line(window) == ("5 control deadline misses (1 running, 3 waiting for a CPU, 1 unmeasured)")
    # on the sim clock the loops measure no causes: none in the summary, and the line says none
    sim = control_deadlines({"task_controller: task controller": (0, "", {"deadline_misses": "1",
                                                                          "worst_lateness_ms": "11.0"})})
    assert sim["control_deadline_misses_by_cause"] is None and sim["control_worst_miss_interval"] is None
    assert misses_line(sim) == "1 control deadline misses"
    assert _misses_since(sim, sim)["control_deadline_misses_by_cause"] is None
