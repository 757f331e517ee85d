"""The run's monitor and watch: a sheet the fake BOW reports as diverged ends the run as failed, with the
fake BOW's own reason (read from its /diagnostics status, as the monitor reads it in a run); a restarted node's
endpoints are told from its predecessor's (what a node fault waits for before the simulation goes on); the
control loops' real-time priority reaches every thread of their processes."""
import os
import signal
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest
import rclpy
from conftest import make_context, spin_until
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from bow_cloth_bringup import wakeup_probe
from bow_cloth_bringup.cotransport import prepare, watch
from bow_cloth_bringup.graph import (
    HOLD_STATUS_SLACK,
    RT_PRIORITY,
    Monitor,
    ProcessGraph,
    _replaced,
    endpoint_gids,
    realtime_priority,
)
from bow_cloth_bringup.run_config import RunConfig
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor


def test_a_diverged_sheet_ends_the_run_with_the_fake_bows_reason(ros_context, tmp_path):
    monitor = Monitor(ros_context, tmp_path / "recording.mcap", images=False)
    sender = Node("fake_bow_stand_in", context=ros_context)
    pub = sender.create_publisher(ros_io.msg_class(bow.DIAGNOSTICS), bow.DIAGNOSTICS.name, ros_io.qos(bow.DIAGNOSTICS))
    ex = LeanExecutor(context=ros_context)
    ex.add_node(monitor.node)
    ex.add_node(sender)
    try:
        ok = ros_io.status_msg("fake_bow: fake BOW", "bow_sim_bridge", DiagnosticStatus.OK, "running",
                               {"sheet": "ok"}, ros_io.time_msg(0.0))
        why = "not publishing the sheet: sheet diverged at step 12: a node position became non-finite"
        bad = ros_io.status_msg("fake_bow: fake BOW", "bow_sim_bridge", DiagnosticStatus.ERROR, why,
                                {"sheet": "diverged"}, ros_io.time_msg(0.0))
        pub.publish(ok)
        assert spin_until(ex, lambda: "fake_bow: fake BOW" in monitor.status, 10.0)
        assert monitor.sheet_failure is None
        pub.publish(bad)
        assert spin_until(ex, lambda: monitor.sheet_failure is not None, 10.0)
        plan = prepare(RunConfig(out=str(tmp_path / "run"), quiet=True))
        graph = SimpleNamespace(monitor=monitor, sample_memory=lambda: None, failure=lambda: None,
                                node_fault=lambda *a: None, note_sim_time=lambda t: None)
        ending = watch(graph, plan)
        assert not ending.completed and "sheet's simulation failed" in ending.reason and why in ending.reason
    finally:
        ex.remove_node(sender)
        ex.remove_node(monitor.node)
        sender.destroy_node()
        monitor.close()
        ex.shutdown()


class _Controller:
    """Stands in for the task controller's statuses and the fake BOW's /clock, towards a run's Monitor."""

    def __init__(self, ctx, monitor):
        self.monitor, self.node = monitor, Node("task_controller_stand_in", context=ctx)
        def pub(t):
            return self.node.create_publisher(ros_io.msg_class(t), t.name, ros_io.qos(t))
        self.diag, self.clock = pub(bow.DIAGNOSTICS), pub(bow.CLOCK)
        self.ex = LeanExecutor(context=ctx)
        self.ex.add_node(monitor.node)
        self.ex.add_node(self.node)
        assert spin_until(self.ex, lambda: self.diag.get_subscription_count() > 0
                          and (monitor.wall_clock or self.clock.get_subscription_count() > 0), 10.0)

    def at(self, t: float) -> None:
        """The run's clock at ``t`` [s], once the monitor reads it."""
        self.clock.publish(Clock(clock=ros_io.time_msg(t)))
        assert spin_until(self.ex, lambda: abs(self.monitor.sim_time - t) < 1e-9, 5.0), self.monitor.sim_time

    def status(self, t: float, mode: str, since: float | None, stamp_offset: float = 0.0) -> None:
        """The controller's status stamped ``t`` [s] (plus ``stamp_offset``: a wall clock's seconds), once the monitor
        has taken it."""
        values = {"mode": mode} if since is None else {"mode": mode, "mode_since_s": f"{since + stamp_offset:.4f}"}
        msg = ros_io.status_msg("task_controller: task controller", "bow", DiagnosticStatus.OK, mode, values,
                                ros_io.time_msg(t + stamp_offset))
        self.monitor.status.pop("task_controller: task controller", None)  # to see this one arrive
        self.diag.publish(msg)
        assert spin_until(self.ex, lambda: "task_controller: task controller" in self.monitor.status, 5.0), t

    def close(self) -> None:
        self.ex.remove_node(self.node)
        self.ex.remove_node(self.monitor.node)
        self.node.destroy_node()
        self.monitor.close()
        self.ex.shutdown()


def test_a_hold_is_timed_by_the_task_controllers_ticks_not_its_statuses(ros_context, tmp_path):
    """A hold of 1.78 s whose end the 4-Hz status shows 0.22 s late has not reached ``max_hold`` (2 s), even once
    the run's clock has passed its start plus 2 s (when its arrival-timed length had); one of 2 s ends the run,
    from its first tick."""
    c = _Controller(ros_context, Monitor(ros_context, tmp_path / "recording.mcap", images=False))
    try:
        c.at(1.0)
        c.status(1.0, "tracking", 0.5)
        for t in (2.0, 2.25, 2.5, 2.75, 3.0, 3.25, 3.5):  # held from 1.75 s ...
            c.at(t)
            c.status(t, "holding", 1.75)
            assert c.monitor.holding_since == (1.75, "holding") and c.monitor.held_for == pytest.approx(t - 1.75)
        c.at(3.76)  # ... until 3.533 s, which the status of 3.75 s shows
        assert not c.monitor.hold_reached(2.0)
        c.status(3.75, "tracking", 3.533)
        assert c.monitor.holding_since is None and not c.monitor.hold_reached(2.0)
        for t in (4.25, 4.5, 4.75, 5.0):  # a hold from 4.2 s
            c.at(t)
            c.status(t, "holding", 4.2)
        c.at(5.25)
        c.status(5.25, "holding", 5.1)  # a short return to tracking between two statuses: a new hold
        assert c.monitor.holding_since == (5.1, "holding") and c.monitor.held_for == pytest.approx(0.15)
        for t in (5.5, 5.75, 6.0, 6.25, 6.5, 6.75, 7.0):
            c.at(t)
            c.status(t, "holding", 5.1)
        assert c.monitor.held_for == pytest.approx(1.9) and not c.monitor.hold_reached(2.0)
        c.at(7.25)
        c.status(7.25, "holding", 5.1)
        assert c.monitor.hold_reached(2.0)
        plan = prepare(RunConfig(out=str(tmp_path / "run"), quiet=True))
        graph = SimpleNamespace(monitor=c.monitor, sample_memory=lambda: None, failure=lambda: None,
                                node_fault=lambda *a: None, note_sim_time=lambda t: None)
        ending = watch(graph, plan)
        assert not ending.completed and ending.reason.startswith("the robot held still for 2 s from t = 5.1 s")
    finally:
        c.close()


def test_a_hold_whose_statuses_stop_is_timed_by_the_runs_clock(ros_context, tmp_path):
    """A controller that stops reporting during a hold (dead or hung): reached HOLD_STATUS_SLACK after max_hold by
    the run's own time. A status without mode_since_s is timed from its arrival."""
    c = _Controller(ros_context, Monitor(ros_context, tmp_path / "recording.mcap", images=False))
    try:
        c.at(1.0)
        c.status(1.0, "tracking", 0.5)
        c.at(2.0)
        c.status(2.0, "holding", 1.9)
        c.at(1.9 + 2.0 + HOLD_STATUS_SLACK - 0.01)
        assert not c.monitor.hold_reached(2.0)
        c.at(1.9 + 2.0 + HOLD_STATUS_SLACK + 0.01)
        assert c.monitor.hold_reached(2.0)
        c.status(5.0, "tracking", 4.95)
        c.at(6.0)
        c.status(6.0, "holding", None)  # from the status's arrival
        assert c.monitor.holding_since == (6.0, "holding") and not c.monitor.hold_reached(2.0)
        c.at(8.0)
        c.status(8.0, "holding", None)
        assert c.monitor.held_for == pytest.approx(2.0) and c.monitor.hold_reached(2.0)
    finally:
        c.close()


def test_on_the_wall_clock_a_hold_is_timed_from_the_runs_origin(ros_context, tmp_path):
    """On the wall clock the statuses carry seconds since 1970: the hold's start is said in the run's time (since
    the fake BOW's clock_origin); before the origin is known, from the status's arrival."""
    c = _Controller(ros_context, Monitor(ros_context, tmp_path / "recording.mcap", images=False, wall_clock=True))
    try:
        wall = time.time()
        c.status(0.0, "tracking", 0.0, stamp_offset=wall)
        c.status(0.5, "holding", 0.25, stamp_offset=wall)  # no origin yet
        assert c.monitor.holding_since == (0.0, "holding")
        c.status(0.6, "tracking", 0.55, stamp_offset=wall)
        c.monitor.origin = wall - 10.0  # the run's time 0 was 10 s before ``wall``
        c.status(0.5, "holding", 0.25, stamp_offset=wall)
        assert c.monitor.holding_since[0] == pytest.approx(10.25, abs=1e-3)
        assert c.monitor.held_for == pytest.approx(0.25, abs=1e-3)
    finally:
        c.close()


def test_a_restarted_nodes_endpoints_are_told_from_its_predecessors(ros_domain):
    # the killed node and its replacement share a name; only the endpoints' GIDs tell them apart (three contexts:
    # three participants, as three processes)
    contexts = [make_context(ros_domain) for _ in range(3)]
    try:
        observer = Node("observer", context=contexts[0])
        ex = LeanExecutor(context=contexts[0])
        ex.add_node(observer)

        def worker(ctx):
            node = Node("worker", context=ctx)
            node.create_publisher(String, "out", 1)
            node.create_subscription(String, "in", lambda m: None, 1)
            return node

        def listed():  # the workers' own endpoints (same-named nodes of one process share a /rosout publisher)
            gids = endpoint_gids(observer, "worker")
            return {k: gids.get(k, set()) for k in (("pub", "/out"), ("sub", "/in"))}

        first = worker(contexts[1])
        assert spin_until(ex, lambda: all(listed().values()), 10.0)
        old = listed()
        assert all(len(g) == 1 for g in old.values()) and not _replaced(old, old)
        assert endpoint_gids(observer, "nobody") == {}
        assert not _replaced({}, {}) and _replaced({}, old)  # nothing listed before: any endpoint of the new one
        second = worker(contexts[2])
        assert spin_until(ex, lambda: all(len(g) == 2 for g in listed().values()), 10.0)
        assert not _replaced(old, listed())  # new ones listed, but the old ones are still there
        first.destroy_node()
        assert spin_until(ex, lambda: _replaced(old, listed()), 10.0)
        second.destroy_node()
    finally:
        for ctx in contexts:
            rclpy.try_shutdown(context=ctx)


def test_the_control_loops_priority_reaches_every_thread_of_their_processes():
    """As ``chrt -f`` on a robot computer: each thread of the process (a node's executor, DDS's own), not the
    process's main thread alone."""
    script = ("import threading, time\n"
              "for _ in range(3): threading.Thread(target=time.sleep, args=(30,), daemon=True).start()\n"
              "print(flush=True); time.sleep(30)")
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE)
    try:
        child.stdout.readline()  # its threads are up
        tids = [int(t) for t in os.listdir(f"/proc/{child.pid}/task")]
        assert len(tids) >= 4
        allowed = realtime_priority([child.pid])
        if not allowed:  # no CAP_SYS_NICE: said, not hidden; the call itself must then be refused
            with pytest.raises(PermissionError):
                os.sched_setscheduler(tids[0], os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
            pytest.skip("SCHED_FIFO is not allowed here")
        assert all(os.sched_getscheduler(t) == os.SCHED_FIFO for t in tids)
        assert all(os.sched_getparam(t).sched_priority == RT_PRIORITY for t in tids)
        assert not realtime_priority([child.pid, 2 ** 22 + 1])  # a process that is gone: refused, not raised
    finally:
        child.kill()
        child.wait()


def test_the_chain_runs_above_the_robots_side_and_the_qp_above_the_task_controller():
    """The QP over the task controller over the robot's side (here the arms' bridge): the priorities that reach
    each process's threads, as Linux reports them."""
    graph = ProcessGraph.__new__(ProcessGraph)  # its processes only: sleepers under the nodes' names
    graph.procs = {n: subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
                   for n in ("baxter_arms", "task_controller", "wholebody_qp")}
    try:
        if not graph.realtime_priority(list(graph.procs)):
            pytest.skip("SCHED_FIFO is not allowed here")
        got = {n: os.sched_getparam(p.pid).sched_priority for n, p in graph.procs.items()}
        assert got["wholebody_qp"] > got["task_controller"] > got["baxter_arms"] == RT_PRIORITY, got
        assert got["wholebody_qp"] < wakeup_probe.PRIORITY  # the machine's probe stays above them all
    finally:
        for p in graph.procs.values():
            p.kill()
            p.wait()


def test_a_nodes_child_processes_are_found():
    """The fake BOW's render child gets the camera's priority: found from the node's process, not by name."""
    script = ("import subprocess, sys, time\n"
              "kid = subprocess.Popen(['sleep', '30'])\n"
              "print(kid.pid, flush=True); time.sleep(30)")
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE)
    kid = int(parent.stdout.readline())
    try:
        graph = ProcessGraph.__new__(ProcessGraph)  # only its processes: no nodes started
        graph.procs = {"fake_bow": parent}
        assert graph.children("fake_bow") == [kid]
    finally:
        os.kill(kid, signal.SIGKILL)
        parent.kill()
        parent.wait()
    assert graph.children("fake_bow") == []  # gone: none, not an error
