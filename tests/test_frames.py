"""The pose lookup and the whole-body QP take poses, hands and twists only in ``odom``: anything else is rejected,
counted as ``wrong_frame`` and never used. (The task controller's and the hand extraction's frame checks are
tested with their nodes, in test_control_nodes.py and test_hand_extraction_node.py.)"""
from __future__ import annotations

import numpy as np
import pytest
from conftest import spin_until
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.resources import config_dir
from bow_cloth_control.robot_state import zero_twist_stamped
from bow_cloth_control.task_frame import task_frame
from bow_cloth_control.wholebody_qp_node import WholeBodyQpNode
from bow_cloth_planner.lookup_node import PoseLookup, frame_msgs
from bow_cloth_planner.table import PoseTable, desired_robot_frame
from bow_sim_bridge.fake_bow_node import CARRY_ARMS

REJECT_HOLD = 0.3  # [s] of wall time (the node runs without sim time here)


class Person(Node):
    """Publishes the human frame and hands; records the lookup's output and diagnostics."""

    def __init__(self, context):
        super().__init__("person", context=context)
        def p(t):
            return self.create_publisher(ros_io.msg_class(t), t.name, ros_io.qos(t))
        self.pub_frame, self.pub_hands = p(bow.HUMAN_TASK_FRAME), p(bow.HUMAN_HANDS)
        self.frames, self.hands, self.diag, self.none = [], [], [], []
        for t, store in ((bow.DESIRED_TASK_FRAME, self.frames), (bow.DESIRED_HANDS, self.hands),
                         (bow.DIAGNOSTICS, self.diag), (bow.NO_DESIRED_HANDS, self.none)):
            self.create_subscription(ros_io.msg_class(t), t.name, store.append, ros_io.qos(t))

    def send(self, t: float, frame_id=bow.FRAME_ODOM, hands_frame_id=bow.FRAME_ODOM):
        """The person 1.5 m ahead of the robot, facing it, hands 0.35 m apart, stamped ``t`` [s]."""
        pose, hands = frame_msgs(HUMAN, ros_io.time_msg(t))
        pose.header.frame_id, hands.header.frame_id = frame_id, hands_frame_id
        self.pub_frame.publish(pose)
        self.pub_hands.publish(hands)


HUMAN = task_frame(np.array([1.5, -0.175, 0.85]), np.array([1.5, 0.175, 0.85]))  # facing the robot (-x)


@pytest.fixture
def lookup(ros_context):
    ex = LeanExecutor(context=ros_context)
    node = PoseLookup(context=ros_context, parameter_overrides=[Parameter("reject_hold", value=REJECT_HOLD),
                                                                 Parameter("diagnostics_period", value=0.1)])
    person = Person(ros_context)
    for n in (node, person):
        ex.add_node(n)
    assert spin_until(ex, lambda: person.pub_frame.get_subscription_count() > 0
                      and person.pub_hands.get_subscription_count() > 0
                      and node.pub_frame.get_subscription_count() > 0, 10.0)
    yield ex, node, person
    for n in (person, node):
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()


def test_lookup_rejects_human_input_in_another_frame(lookup):
    ex, node, person = lookup
    person.send(1.0)
    assert spin_until(ex, lambda: len(person.frames) == 1 and len(person.hands) == 1, 5.0)
    expected, _ = desired_robot_frame(HUMAN, PoseTable.load(str(config_dir() / "pose_lookup.json")))
    np.testing.assert_allclose(ros_io.position_from_msg(person.frames[0].pose), expected.p, atol=1e-9)
    assert person.frames[0].header.frame_id == bow.FRAME_ODOM
    t = 1.0
    for count, kwargs, what in [(1, {"frame_id": "map"}, "human task frame in frame 'map'"),
                                (2, {"hands_frame_id": bow.FRAME_BASE}, "human hands in frame 'base_link'"),
                                (3, {"frame_id": ""}, "human task frame in frame ''")]:
        t += 0.1
        person.send(t, **kwargs)
        assert spin_until(ex, lambda: node.counts["wrong_frame"] == count, 5.0)
        assert node.counts["rejected"] == count and f"{what}, expected 'odom'" in node.reason
        # the rejected input's stamp, said: a reader waiting on the frame goes on
        assert spin_until(ex, lambda: _last_none(person) == pytest.approx(t), 5.0)
        t += 0.1
        person.send(t)  # right after: held back for reject_hold, as after a NaN frame
        assert spin_until(ex, lambda: node.counts["held"] == count, 5.0)
        assert spin_until(ex, lambda: _last_none(person) == pytest.approx(t), 5.0)
        spin_until(ex, lambda: False, 0.1)
        assert len(person.frames) == 1 and len(person.hands) == 1  # nothing from either
    spin_until(ex, lambda: False, REJECT_HOLD + 0.1)
    none = len(person.none)
    assert none == 6  # one for each rejected and each held input
    person.send(t + 0.1)  # the right frame, after the hold: used
    assert spin_until(ex, lambda: len(person.frames) == 2 and len(person.hands) == 2, 5.0)
    assert ros_io.time_from_msg(person.frames[1].header.stamp) == pytest.approx(t + 0.1)
    assert node.counts["wrong_frame"] == 3 and node.counts["published"] == 2
    person.send(t + 0.1)  # not newer than the last: rejected, and said
    assert spin_until(ex, lambda: len(person.none) == none + 1, 5.0)
    assert ros_io.time_from_msg(person.none[-1].stamp) == pytest.approx(t + 0.1)
    assert len(person.frames) == 2  # (a published frame has no "no desired hands")

    def reported():
        values = {kv.key: kv.value for m in person.diag[-1:] for kv in m.status[0].values}
        return values.get("wrong_frame") == "3"
    assert spin_until(ex, reported, 5.0)


def _last_none(person) -> float | None:
    """The stamp [s] of the lookup's latest /robot/no_desired_hands."""
    return ros_io.time_from_msg(person.none[-1].stamp) if person.none else None


class Robot(Node):
    """A standing robot on a clock the test steps: clock, joint states and odom each period; gripper twists and
    human hands on request; records the QP's arm commands."""

    def __init__(self, context):
        super().__init__("robot", context=context)
        def p(t):
            return self.create_publisher(ros_io.msg_class(t), t.name, ros_io.qos(t))
        self.pub_clock, self.pub_joints, self.pub_odom = p(bow.CLOCK), p(bow.JOINT_STATES), p(bow.ODOM)
        self.pub_left, self.pub_right, self.pub_hands = p(bow.LEFT_GRIPPER_TWIST), p(bow.RIGHT_GRIPPER_TWIST), \
            p(bow.HUMAN_HANDS)
        self.arm = []
        self.create_subscription(ros_io.msg_class(bow.ARM_VELOCITY_COMMAND), bow.ARM_VELOCITY_COMMAND.name,
                                 lambda m: self.arm.append(np.array(m.data)), ros_io.qos(bow.ARM_VELOCITY_COMMAND))
        self.t = 1.0

    def publishers(self):
        return (self.pub_clock, self.pub_joints, self.pub_odom, self.pub_left, self.pub_right, self.pub_hands)

    def step(self, ex, twist_frame: str | None = bow.FRAME_ODOM) -> np.ndarray:
        """One QP period: a fresh state and (unless ``twist_frame`` is None) a 5 cm/s forward twist per gripper
        in ``twist_frame``; returns the QP's arm command of that period."""
        self.t = round(self.t + 0.01, 9)
        stamp = ros_io.time_msg(self.t)
        self.pub_clock.publish(Clock(clock=stamp))
        names = bow.JOINT_STATE_NAMES
        q = np.append(np.array(CARRY_ARMS), 0.0)
        self.pub_joints.publish(ros_io.joint_state_msg(names, q, np.zeros(len(names)), stamp))
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, bow.FRAME_ODOM, bow.FRAME_BASE
        odom.pose.pose.orientation.w = 1.0
        self.pub_odom.publish(odom)
        if twist_frame is not None:
            for pub in (self.pub_left, self.pub_right):
                msg = zero_twist_stamped(stamp, twist_frame)
                msg.twist.linear.x = 0.05
                pub.publish(msg)
        n = len(self.arm)
        spin_until(ex, lambda: len(self.arm) > n, 2.0, step=0.002)
        return self.arm[-1]

    def hands(self, frame_id: str) -> None:
        msg = PoseArray(poses=[ros_io.pose_msg(h) for h in HUMAN.hands()])
        msg.header.stamp, msg.header.frame_id = ros_io.time_msg(self.t), frame_id
        self.pub_hands.publish(msg)


@pytest.fixture
def qp(ros_context):
    ex = LeanExecutor(context=ros_context)
    node = WholeBodyQpNode(context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)])
    robot = Robot(ros_context)
    for n in (node, robot):
        ex.add_node(n)
    assert spin_until(ex, lambda: all(p.get_subscription_count() > 0 for p in robot.publishers())
                      and node.pub_arm.get_subscription_count() > 0, 10.0)
    yield ex, node, robot
    for n in (robot, node):
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()


def test_qp_rejects_gripper_twists_and_hands_in_another_frame(qp):
    ex, node, robot = qp
    moving = [robot.step(ex) for _ in range(5)][-1]
    assert np.any(moving != 0.0)  # twists in odom: the arms move
    for k, frame in enumerate(("base_link", ""), start=1):
        assert np.all(robot.step(ex, twist_frame=frame) == 0.0)  # not used: the QP commands zero
        assert node.counts["wrong_frame"] == k and "gripper twist in frame" in node.last_rejection
        assert np.all(robot.step(ex, twist_frame=None) == 0.0)  # and does not fall back on the older twists
        assert np.any(robot.step(ex) != 0.0)  # the right frame is taken again
    robot.hands("base_link")
    assert spin_until(ex, lambda: node.counts["wrong_frame"] == 3, 5.0)
    assert node.hands is None and "human hands in frame 'base_link'" in node.last_rejection
    robot.hands(bow.FRAME_ODOM)
    assert spin_until(ex, lambda: node.hands is not None, 5.0)
    assert node.counts["wrong_frame"] == 3
