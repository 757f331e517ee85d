"""The task controller and whole-body QP nodes drive the fake BOW's grippers to a desired task frame,
stay within limits, and command zero as soon as their input is stale or bad."""
from __future__ import annotations

import math

import general_robotics_toolbox as rox
import numpy as np
import pytest
from conftest import spin_until
from geometry_msgs.msg import PoseArray, PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.task_controller_node import TaskControllerNode
from bow_cloth_control.task_frame import TaskFrame, task_frame
from bow_cloth_control.wholebody_qp_node import WholeBodyQpNode
from bow_sim_bridge.fake_bow_node import FakeBow

SIM = [Parameter("use_sim_time", value=True)]


class Target(Node):
    """Publishes a desired task frame (PoseStamped + PoseArray, one stamp) and records commands."""

    def __init__(self, context):
        super().__init__("target", context=context, parameter_overrides=SIM)
        def p(t):
            return self.create_publisher(ros_io.msg_class(t), t.name, ros_io.qos(t))
        self.pub_frame, self.pub_hands = p(bow.DESIRED_TASK_FRAME), p(bow.DESIRED_HANDS)
        self.arm, self.base, self.diag = [], [], []
        for t, store in ((bow.ARM_VELOCITY_COMMAND, self.arm), (bow.CMD_VEL, self.base), (bow.DIAGNOSTICS, self.diag)):
            self.create_subscription(ros_io.msg_class(t), t.name,
                                     lambda m, s=store: s.append((self.get_clock().now().nanoseconds * 1e-9, m)),
                                     ros_io.qos(t))

    def send(self, frame: TaskFrame, nan: bool = False):
        stamp = self.get_clock().now().to_msg()
        q = frame.quat_wxyz
        msg = PoseStamped(pose=ros_io.pose_msg(frame.p, (q[1], q[2], q[3], q[0])))
        msg.header.stamp, msg.header.frame_id = stamp, bow.FRAME_ODOM
        left, right = frame.hands()
        if nan:
            left = left * math.nan
        hands = PoseArray(poses=[ros_io.pose_msg(left), ros_io.pose_msg(right)])
        hands.header.stamp, hands.header.frame_id = stamp, bow.FRAME_ODOM
        self.pub_frame.publish(msg)
        self.pub_hands.publish(hands)


@pytest.fixture
def graph(ros_context):
    ex = SingleThreadedExecutor(context=ros_context)
    sim = FakeBow(context=ros_context, parameter_overrides=[
        Parameter("real_time_factor", value=1.0), Parameter("cloth", value=False), Parameter("camera_rate", value=0.0)])
    task = TaskControllerNode(context=ros_context, parameter_overrides=SIM)
    qp = WholeBodyQpNode(context=ros_context, parameter_overrides=SIM)
    target = Target(ros_context)
    nodes = [sim, task, qp, target]
    for n in nodes:
        ex.add_node(n)
    yield ex, sim, task, qp, target
    for n in reversed(nodes):
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()


def _current_frame(sim):
    return task_frame(sim.world.link_pose(bow.LINK_LEFT_GRIPPER)[0], sim.world.link_pose(bow.LINK_RIGHT_GRIPPER)[0])


def _drive(ex, sim, target, frame, seconds):
    end = sim.sim_time + seconds
    while sim.sim_time < end:
        target.send(frame)
        spin_until(ex, lambda: False, 0.01)


def test_grippers_reach_the_desired_frame_within_limits(graph):
    ex, sim, task, qp, target = graph
    assert spin_until(ex, lambda: sim.sim_time > 0.3, 10.0)
    start = _current_frame(sim)
    goal = TaskFrame(start.p + [0.06, 0.04, 0.03], rox.R2q(rox.rot([0, 0, 1], 0.08)), start.w + 0.03)
    _drive(ex, sim, target, goal, 8.0)
    reached = _current_frame(sim)
    assert np.linalg.norm(reached.p - goal.p) < 0.01 and abs(reached.w - goal.w) < 0.01
    angle = np.degrees(np.arccos(np.clip((np.trace(goal.R.T @ reached.R) - 1) / 2, -1, 1)))
    assert angle < 1.0
    assert qp.counts["qp_failures"] == 0 and qp.qp_status == "solved" and task.mode == "tracking"
    u = np.array([m.data for _, m in target.arm])
    assert np.all(np.abs(u) <= np.tile([1.5] * 4 + [4.0] * 3, 2) + 1e-9)
    assert sim.counts["arm_rejected"] == 0 and sim.counts["base_rejected"] == 0


def test_stale_or_bad_target_gives_zero_within_one_period(graph):
    ex, sim, task, qp, target = graph
    assert spin_until(ex, lambda: sim.sim_time > 0.3, 10.0)
    start = _current_frame(sim)
    goal = TaskFrame(start.p + [0.3, 0.0, 0.0], start.quat_wxyz, start.w)  # far: commands stay non-zero
    _drive(ex, sim, target, goal, 1.0)
    assert any(abs(m.twist.linear.x) > 0.01 for _, m in target.base[-5:])
    t_last = sim.sim_time
    spin_until(ex, lambda: sim.sim_time > t_last + 0.6, 10.0)  # the target stops coming
    # within target_timeout (0.3 s) + one task period + one QP period of sim time, everything is zero
    late = [(t, m) for t, m in target.base if t > t_last + 0.3 + 0.02 + 0.02]
    assert late and all(m.twist.linear.x == 0.0 and m.twist.angular.z == 0.0 for _, m in late)
    assert all(not any(m.data) for t, m in target.arm if t > t_last + 0.34)
    assert task.mode == "holding" and "old" in task.reason
    # a NaN target is rejected and never acted on
    before = task.counts["rejected"]
    for _ in range(5):
        target.send(goal, nan=True)
        spin_until(ex, lambda: False, 0.02)
    assert task.counts["rejected"] > before and task.mode == "holding"
