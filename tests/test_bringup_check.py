"""``bow-cloth check`` against the fake BOW (everything passes), against nothing (every check fails), and its
clock check against a publisher whose clock is off."""
import re
import threading
import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from bow_cloth_bringup.bringup_check import CLOCK_TOLERANCE, clock_check, run_checks
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_sim_bridge.fake_bow_node import FakeBow


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
def test_check_passes_against_the_fake_bow(ros_context, ros_domain):
    sim = FakeBow(context=ros_context, parameter_overrides=[Parameter("cloth", value=False)])
    ex = LeanExecutor(context=ros_context)
    ex.add_node(sim)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    try:
        checks = run_checks(timeout=4.0, domain_id=ros_domain, print_lines=False)
    finally:
        ex.shutdown()
        sim.destroy_node()
    failed = [c.line() for c in checks if not c.ok]
    assert not failed
    names = {c.name for c in checks}
    assert {"rate /joint_states", "joint names", "robot_description", "camera color", "camera depth",
            "clock /joint_states", "controller /cmd_vel"} <= names


def test_check_fails_without_a_robot(ros_domain, capsys):
    checks = run_checks(timeout=1.0, domain_id=ros_domain)
    assert not any(c.ok for c in checks if c.name != "clock")
    assert "FAIL:" in capsys.readouterr().out


def test_the_clock_check_judges_an_offset_not_a_few_late_deliveries():
    rng = np.random.default_rng(3)
    on_time = rng.uniform(0.0, 0.02, 100)  # [s] delivery latency of a synchronised publisher
    late = on_time.copy()
    late[::10] += 2 * CLOCK_TOLERANCE  # a tenth delivered late (a loaded machine): the clocks still agree
    assert clock_check("/odom", on_time).ok and clock_check("/odom", late).ok
    assert re.search(r", 5\d\d ms at most", clock_check("/odom", late).detail)  # the worst is shown
    for offset in (1.2 * CLOCK_TOLERANCE, -1.2 * CLOCK_TOLERANCE):  # behind, or ahead (stamps from the future)
        assert not clock_check("/odom", on_time + offset).ok


def test_the_check_fails_joint_states_from_a_clock_out_of_sync(ros_context, ros_domain):
    """On the wall clock, /joint_states stamped 0.6 s behind, /odom and the camera stamped now: the joint states'
    clock check fails, and so does the camera's against them."""
    node = Node("skewed_robot", context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=False)])
    js = node.create_publisher(ros_io.msg_class(bow.JOINT_STATES), bow.JOINT_STATES.relative,
                               ros_io.qos(bow.JOINT_STATES))
    odom = node.create_publisher(ros_io.msg_class(bow.ODOM), bow.ODOM.relative, ros_io.qos(bow.ODOM))
    image = node.create_publisher(ros_io.msg_class(bow.COLOR_IMAGE), bow.COLOR_IMAGE.relative,
                                  ros_io.qos(bow.COLOR_IMAGE))
    zeros = np.zeros(len(bow.JOINT_STATE_NAMES))

    def publish():
        now = time.time()
        js.publish(ros_io.joint_state_msg(bow.JOINT_STATE_NAMES, zeros, zeros, ros_io.time_msg(now - 0.6)))
        o = ros_io.msg_class(bow.ODOM)()
        o.header.stamp, o.header.frame_id = ros_io.time_msg(now), bow.FRAME_ODOM
        odom.publish(o)
        img = ros_io.msg_class(bow.COLOR_IMAGE)(height=2, width=2, encoding="rgb8", step=6, data=bytes(12))
        img.header.stamp, img.header.frame_id = ros_io.time_msg(now), bow.FRAME_CAMERA_OPTICAL
        image.publish(img)

    node.create_timer(0.02, publish)
    ex = LeanExecutor(context=ros_context)
    ex.add_node(node)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    try:
        checks = {c.name: c for c in run_checks(timeout=1.5, domain_id=ros_domain, print_lines=False)}
    finally:
        ex.shutdown()
        node.destroy_node()
    assert not checks["clock /joint_states"].ok, checks["clock /joint_states"].line()
    behind = int(re.search(r"(-?\d+) ms behind", checks["clock /joint_states"].detail).group(1))
    assert 600 <= behind < 700, checks["clock /joint_states"].line()
    assert checks["clock /odom"].ok, checks["clock /odom"].line()
    assert checks["clock /head_camera/color/image_raw"].ok
    assert not checks["clock camera vs joints"].ok, checks["clock camera vs joints"].line()
    ahead = int(re.search(r"(\d+) ms ahead of", checks["clock camera vs joints"].detail).group(1))
    assert 550 <= ahead < 700, checks["clock camera vs joints"].line()
