"""The controllers' robot model: a ``urdf_path`` parameter, else the robot's own ``/robot_description`` (the
shipped URDF until it arrives); a description that does not build is counted and the model kept."""
from __future__ import annotations

import pytest
from conftest import spin_until
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.resources import urdf_path
from bow_cloth_control.task_controller_node import TaskControllerNode
from bow_cloth_control.wholebody_qp_node import WholeBodyQpNode
from bow_cloth_perception.hand_extraction_node import HandExtraction

SHOULDER = 'upper="1.70167993878" velocity="1.5" effort="50"/><dynamics damping="0.7" friction="0"/></joint>'
HEAD = '<joint name="head_pan" type="revolute"><parent link="torso"/><child link="head"/><origin xyz="0.06 0 0.686"'


def _other_robot() -> str:
    """The shipped URDF with the left shoulder's s0 upper limit 0.3 rad lower and the head 0.1 m higher."""
    text = urdf_path().read_text()
    assert text.count(SHOULDER) >= 1 and text.count(HEAD) == 1
    text = text.replace('<limit lower="-1.70167993878" ' + SHOULDER,
                        '<limit lower="-1.70167993878" ' + SHOULDER.replace("1.70167993878", "1.40167993878"), 1)
    return text.replace(HEAD, HEAD.replace('0.686"', '0.786"'))


def test_a_urdf_path_parameter_is_the_model(ros_context, tmp_path):
    path = tmp_path / "other.urdf"
    path.write_text(_other_robot())
    node = WholeBodyQpNode(context=ros_context, parameter_overrides=[Parameter("urdf_path", value=str(path))])
    try:
        assert node.controller.kin.upper[0] == pytest.approx(1.40167993878)
        assert node.controller.limits.joint_upper[0] == pytest.approx(1.40167993878)
        assert node.model.source == "parameter urdf_path"
    finally:
        node.destroy_node()


def test_the_robots_description_replaces_the_shipped_model(ros_context):
    ex = LeanExecutor(context=ros_context)
    qp, task, hands = (WholeBodyQpNode(context=ros_context), TaskControllerNode(context=ros_context),
                       HandExtraction(context=ros_context))
    robot = Node("robot", context=ros_context)
    pub = robot.create_publisher(String, bow.ROBOT_DESCRIPTION.relative, ros_io.qos(bow.ROBOT_DESCRIPTION))
    nodes = (qp, task, hands, robot)
    for n in nodes:
        ex.add_node(n)
    try:
        shipped_upper = qp.controller.kin.upper[0]
        head_z = hands.camera.T_base_camera(0.0)[2, 3]
        gripper = task.kin.grippers(qp.controller.kin.lower * 0.0, (0.0, 0.0, 0.0))[0][1]
        pub.publish(String(data=urdf_path().read_text()))  # the model in use: nothing to rebuild
        spin_until(ex, lambda: False, 0.3)
        assert all(n.model.source == "the shipped config/bow.urdf" for n in (qp, task, hands))
        pub.publish(String(data=_other_robot()))
        assert spin_until(ex, lambda: all(n.model.source == "/robot_description" for n in (qp, task, hands)), 10.0)
        assert shipped_upper == pytest.approx(1.70167993878)
        assert qp.controller.kin.upper[0] == pytest.approx(1.40167993878)
        assert qp.controller.limits.joint_upper[0] == pytest.approx(1.40167993878)
        assert hands.camera.T_base_camera(0.0)[2, 3] == pytest.approx(head_z + 0.1, abs=1e-9)
        assert task.kin.lower[0] == qp.controller.kin.lower[0] and task.kin.upper[0] == pytest.approx(1.40167993878)
        assert task.kin.grippers(qp.controller.kin.lower * 0.0, (0.0, 0.0, 0.0))[0][1] == pytest.approx(gripper)
        # a description that does not build: logged, counted, the model kept
        pub.publish(String(data="<robot name='broken'>"))
        assert spin_until(ex, lambda: all(n.model.rejected == 1 for n in (qp, task, hands)), 10.0)
        assert qp.controller.kin.upper[0] == pytest.approx(1.40167993878)
    finally:
        for n in nodes:
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
