"""The commanded odometry: the unicycle's arc, exactly; the node integrates valid commands and nothing else."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from conftest import spin_until
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_robot_bridge.commanded_odom_node import CommandedOdom, unicycle_step


@pytest.mark.parametrize("v, omega", [(0.3, 0.0), (0.3, 0.5), (-0.2, -1.0), (0.0, 0.8)])
def test_the_step_is_the_unicycles_exact_motion(v, omega):
    # against the ODE integrated in many small steps (x' = v cos th, y' = v sin th, th' = omega)
    start, dt, n = (0.4, -0.2, 0.7), 1.5, 20000
    x, y, th = start
    h = dt / n
    for _ in range(n):  # midpoint rule
        tm = th + 0.5 * h * omega
        x, y, th = x + h * v * math.cos(tm), y + h * v * math.sin(tm), th + h * omega
    np.testing.assert_allclose(unicycle_step(start, v, omega, dt), (x, y, th), atol=1e-9)


def _pose(msg: Odometry) -> tuple[float, float, float]:
    q = msg.pose.pose.orientation
    return msg.pose.pose.position.x, msg.pose.pose.position.y, 2.0 * math.atan2(q.z, q.w)


def test_the_node_follows_the_commanded_arc_and_ignores_bad_commands(ros_context):
    node = CommandedOdom(context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=False), Parameter("diagnostics_period", value=0.1)])
    probe = Node("probe", context=ros_context)
    odom, diag = [], []
    probe.create_subscription(Odometry, bow.ODOM.relative, odom.append, ros_io.qos(bow.ODOM))
    probe.create_subscription(DiagnosticArray, bow.DIAGNOSTICS.relative, lambda m: diag.extend(m.status),
                              ros_io.qos(bow.DIAGNOSTICS))
    pub = probe.create_publisher(Twist, bow.CMD_VEL.relative, ros_io.qos(bow.CMD_VEL))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(probe)
    try:
        assert spin_until(ex, lambda: len(odom) > 10, 3.0)
        assert _pose(odom[-1]) == (0.0, 0.0, 0.0)  # no command, no motion
        v, omega = 0.25, 0.6
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.0:
            cmd = Twist()
            cmd.linear.x, cmd.angular.z = v, omega
            pub.publish(cmd)
            spin_until(ex, lambda: False, 0.02)
        t1 = time.monotonic()
        spin_until(ex, lambda: False, 0.8)  # past the 0.5-s command timeout: stopped
        x, y, th = _pose(odom[-1])
        # on the arc of radius v/omega from the origin, whatever the time the command was in force
        r = v / omega
        assert x == pytest.approx(r * math.sin(th), abs=1e-6)
        assert y == pytest.approx(r * (1.0 - math.cos(th)), abs=1e-6)
        # in force from the first arrival to the timeout after the last (loosely: the scheduler's)
        assert th / omega == pytest.approx(t1 - t0 + 0.5, abs=0.2)
        assert odom[-1].header.frame_id == bow.FRAME_ODOM and odom[-1].child_frame_id == bow.FRAME_BASE
        assert abs(ros_io.time_from_msg(odom[-1].header.stamp) - time.time()) < 0.1
        nan, sliding = Twist(), Twist()
        nan.linear.x, sliding.linear.y = math.nan, 0.1  # a unicycle cannot slide
        for bad in (nan, sliding):  # each on its own: the estimate stays where it is
            before = _pose(odom[-1])
            pub.publish(bad)
            spin_until(ex, lambda: False, 0.3)
            assert _pose(odom[-1]) == pytest.approx(before, abs=1e-12)
        assert spin_until(ex, lambda: any(kv.key == "rejected" and kv.value == "2" for kv in diag[-1].values), 1.0)
        # beyond the chair's limits (1 m/s, 1 rad/s): integrated at them, as the chair would drive
        fast = Twist()
        fast.angular.z = 3.0
        before = _pose(odom[-1])
        pub.publish(fast)
        t_fast = time.monotonic()
        spin_until(ex, lambda: False, 0.3)
        turned = _pose(odom[-1])[2] - before[2]
        # at the chair's 1 rad/s: the tick after the command integrates its whole period with it (a zero-order hold)
        assert 0.0 < turned <= (time.monotonic() - t_fast + 1.0 / node.params.rate) * 1.0 + 1e-6
        assert spin_until(ex, lambda: any(kv.key == "clamped" and kv.value == "1" for kv in diag[-1].values), 1.0)
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()
