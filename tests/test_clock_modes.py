"""The control loop's clock: deadline misses counted as a direct count says, a sim-time node without /clock says
so, the fake BOW's lock-step keeps one command per control period whatever the controller's speed, and its
wall clock stamps what the wall clock says."""
from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import spin_until
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from bow_cloth_bringup.run_config import RunConfig
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.control_clock import TickDeadlines
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.task_controller_node import TaskControllerNode
from bow_sim_bridge.fake_bow_node import FakeBow

PERIOD = 0.01


def _ticks(rng, n, skip_p, late_max):
    """A tick sequence on the grid k * PERIOD (the first on time): (times, latenesses, skipped grid points)."""
    times, lates, skipped = [0.0], [0.0], 0
    for k in range(1, n):
        if k < n - 1 and rng.random() < skip_p:  # (a skipped point shows only by a later tick)
            skipped += 1
            continue
        late = rng.uniform(0.0, late_max)
        times.append(k * PERIOD + late)
        lates.append(late)
    return np.array(times), np.array(lates), skipped


@pytest.mark.parametrize("seed", range(5))
def test_deadline_misses_match_a_direct_count(seed):
    """Late ticks and skipped grid points, counted by the generator that made them: misses = ticks later than
    the deadline + grid points without a tick; worst = the largest lateness, a skipped point's included."""
    rng = np.random.default_rng(seed)
    times, lates, skipped = _ticks(rng, 2000, 0.03, 0.0095)
    d = TickDeadlines(PERIOD, deadline=0.005)
    got = [d.tick(t) for t in times]
    np.testing.assert_allclose(got, lates, atol=1e-12)
    assert d.misses == int(np.sum(lates > 0.005)) + skipped
    # a skipped grid point is late from its own time until the next tick
    grid = np.floor(times / PERIOD + 1e-9)
    skip_late = [t - (a + 1) * PERIOD for t, a, b in zip(times[1:], grid[:-1], grid[1:]) if b - a > 1]
    assert d.worst == pytest.approx(max([*lates, *skip_late]), abs=1e-12)
    assert skipped > 10 and np.sum(lates > 0.005) > 100  # the test exercises both kinds


@pytest.mark.parametrize("seed", range(3))
def test_wall_clock_ticks_on_their_grid_points_are_on_time(seed):
    """On the wall clock a tick's time is ~1.8e9 s in a double (resolved to ~0.24 us) and on-time ticks land
    within that of their grid point: none of them is a miss. The truth is counted in integer nanoseconds, as the
    clock gives them; a tick up to 0.5 us early is on its point."""
    rng = np.random.default_rng(seed)
    t0, period_ns = 1_797_591_903_812_000_000, 10_000_000
    ticks_ns, late_ns, skipped = [t0], [0], 0
    for k in range(1, 6000):
        if k < 5999 and rng.random() < 0.01:
            skipped += 1
            continue
        late = int(rng.uniform(0, 9_500_000)) if rng.random() < 0.1 else int(rng.integers(-500, 500))
        ticks_ns.append(t0 + k * period_ns + late)
        late_ns.append(max(late, 0))
    d = TickDeadlines(PERIOD, deadline=0.005)
    got = [d.tick(ns * 1e-9) for ns in ticks_ns]  # as the nodes convert the clock's nanoseconds
    np.testing.assert_allclose(got, np.array(late_ns) * 1e-9, atol=2e-6)
    assert d.misses == sum(x > 5_000_000 for x in late_ns) + skipped
    assert skipped > 20


def test_a_late_first_tick_does_not_shift_the_grid():
    """The grid is anchored at the first tick; a later tick earlier than its anchor's grid moves the anchor back,
    so ticks on the true grid are on time."""
    d = TickDeadlines(PERIOD)
    assert d.tick(0.004) == 0.0  # 4 ms late, not known yet
    assert d.tick(0.010) == 0.0  # on the true grid: the anchor moves back
    assert d.tick(0.0205) == pytest.approx(0.0005)
    assert d.tick(0.0431) == pytest.approx(0.0131 - 0.01)  # 30 ms skipped: a miss, 13.1 ms late
    assert d.misses == 1 and d.worst == pytest.approx(0.0131)


def test_a_sim_time_node_without_clock_says_so_and_commands_nothing(ros_context):
    """use_sim_time true and no /clock: within 2 s the task controller says so (and publishes no twist); the
    first /clock ends it."""
    ex = LeanExecutor(context=ros_context)
    wall0 = time.monotonic()
    node = TaskControllerNode(context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)])
    probe = Node("probe", context=ros_context)
    twists = []
    probe.create_subscription(ros_io.msg_class(bow.LEFT_GRIPPER_TWIST), bow.LEFT_GRIPPER_TWIST.name,
                              twists.append, ros_io.qos(bow.LEFT_GRIPPER_TWIST))
    clock = probe.create_publisher(Clock, "/clock", ros_io.qos(bow.CLOCK))
    for n in (node, probe):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: node.clock_watch.missing, 3.0)
        assert 2.0 <= time.monotonic() - wall0 < 2.6
        assert twists == [] and node.counts["ticks"] == 0
        t = 1.0

        def clock_ticks():
            nonlocal t
            t += 0.01
            clock.publish(Clock(clock=ros_io.time_msg(t)))
            return node.counts["ticks"] > 5 and twists
        assert spin_until(ex, clock_ticks, 5.0)
        assert not node.clock_watch.missing
    finally:
        for n in (node, probe):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()


class SlowController(Node):
    """The whole-body QP's part in the lock-step: an arm command from a 100 Hz sim-time timer, each tick taking
    ``work`` s of wall time."""

    def __init__(self, context, work: float):
        super().__init__("slow_controller", context=context,
                         parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.work, self.sent = work, 0
        self.pub = self.create_publisher(Float64MultiArray, bow.ARM_VELOCITY_COMMAND.name,
                                         ros_io.qos(bow.ARM_VELOCITY_COMMAND))
        self.timer = self.create_timer(PERIOD, self._tick)

    def _tick(self):
        time.sleep(self.work)
        self.pub.publish(Float64MultiArray(data=[0.0] * bow.N_ARM_JOINTS))
        self.sent += 1


def _commands_per_sim_second(ros_context, lock_step: bool, work: float) -> tuple[float, FakeBow]:
    ex = LeanExecutor(context=ros_context)
    sim = FakeBow(context=ros_context, autostart=False, parameter_overrides=[
        Parameter(k, value=v) for k, v in dict(real_time_factor=0.0, camera_rate=0.0, cloth=False,
                                               lock_step=lock_step, lock_step_wait_wall=0.3).items()])
    ctl = SlowController(ros_context, work)
    for n in (sim, ctl):
        ex.add_node(n)
    try:
        sim.start()
        assert spin_until(ex, lambda: sim.counts["arm_accepted"] > 0, 10.0)
        n0, t0 = sim.counts["arm_accepted"], sim.sim_time
        assert spin_until(ex, lambda: sim.sim_time > t0 + 1.0, 60.0)
        rate = (sim.counts["arm_accepted"] - n0) / (sim.sim_time - t0)
        if lock_step:  # the controller gone: the sim waits lock_step_wait_wall, then runs on
            ex.remove_node(ctl)
            t1 = sim.sim_time
            assert spin_until(ex, lambda: sim.counts["lock_step_timeouts"] == 1 and sim.sim_time > t1 + 1.0, 10.0)
        return rate, sim
    finally:
        sim.stop()
        for n in (sim, ctl):
            n.destroy_node()
        ex.shutdown()


def test_lock_step_keeps_every_control_tick_of_a_slow_controller(ros_context):
    """A controller taking 15 ms of wall time a tick cannot keep a free-running sim's 100 Hz (the sim runs on
    and rcl skips ticks); lock-stepped, it gets every tick's clock and sends 100 commands per sim second."""
    free, _ = _commands_per_sim_second(ros_context, False, 0.015)
    locked, sim = _commands_per_sim_second(ros_context, True, 0.015)
    assert free < 60.0, f"free-running the slow controller kept up ({free:.0f}/s): the test shows nothing"
    assert locked == pytest.approx(100.0, abs=3.0)
    assert sim.counts["lock_step_waits"] >= 90


def test_wall_clock_stamps_wall_time_and_publishes_no_clock(ros_context):
    ex = LeanExecutor(context=ros_context)
    sim = FakeBow(context=ros_context, parameter_overrides=[
        Parameter(k, value=v) for k, v in dict(clock="wall", real_time_factor=5.0, camera_rate=0.0,
                                               cloth=False).items()])
    probe = Node("probe", context=ros_context)
    joints, clocks = [], []
    probe.create_subscription(ros_io.msg_class(bow.JOINT_STATES), bow.JOINT_STATES.name,
                              lambda m: joints.append((m, time.time())), ros_io.qos(bow.JOINT_STATES))
    probe.create_subscription(Clock, "/clock", clocks.append, ros_io.qos(bow.CLOCK))
    for n in (sim, probe):
        ex.add_node(n)
    try:
        wall0, sim0 = time.monotonic(), sim.sim_time
        assert spin_until(ex, lambda: len(joints) > 200, 10.0)
        spin_until(ex, lambda: False, 0.5)
        rtf = (sim.sim_time - sim0) / (time.monotonic() - wall0)
        assert rtf == pytest.approx(1.0, abs=0.15), "the wall clock runs at real time, whatever real_time_factor"
        age = np.array([t - ros_io.time_from_msg(m.header.stamp) for m, t in joints])
        assert np.all(np.abs(age) < 0.05), f"stamps {age.min():.3f}..{age.max():.3f} s from the wall clock"
        assert clocks == []
    finally:
        sim.stop()
        for n in (sim, probe):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()


@pytest.mark.parametrize("kw", [dict(real_time_factor=0.0), dict(real_time_factor=-1.0),
                                dict(real_time_factor=float("nan")), dict(real_time=True, real_time_factor=1.0),
                                dict(real_time=True, fault="nan_hands")])
def test_bad_pacing_is_refused(kw):
    with pytest.raises(ValueError):
        RunConfig(**kw)
