"""``bow-cloth check`` against the physical BOW's bridge, with stand-ins in place of the lab's hosts."""
from __future__ import annotations

import pytest
from rclpy.parameter import Parameter
from robot_standins import StandIn

from bow_cloth_bringup.bringup_check import run_checks
from bow_cloth_bringup.graph import Spinner
from bow_robot_bridge.arms_node import ArmsBridge
from bow_robot_bridge.commanded_odom_node import CommandedOdom
from bow_robot_bridge.kinect_node import KinectBridge

pytestmark = pytest.mark.slow


def test_the_bring_up_check_passes_against_the_bridge(ros_context, ros_domain, tmp_path):
    hosts = [StandIn("arms"), StandIn("peripherals"), StandIn("kinect", "--calibration", str(tmp_path))]
    wall = Parameter("use_sim_time", value=False)
    nodes = []
    try:
        nodes = [ArmsBridge(context=ros_context, parameter_overrides=[
                     wall, Parameter("baxter_url", value=hosts[0].url),
                     Parameter("peripherals_url", value=hosts[1].url)]),
                 KinectBridge(context=ros_context, parameter_overrides=[
                     wall, Parameter("kinect_url", value=hosts[2].url),
                     Parameter("calibration_dir", value=str(tmp_path))]),
                 CommandedOdom(context=ros_context, parameter_overrides=[wall])]
        spinner = Spinner(ros_context, "lean", nodes)
        try:
            checks = run_checks(timeout=4.0, domain_id=ros_domain, print_lines=False)
        finally:
            spinner.stop()
        failed = [c.line() for c in checks if not c.ok]
        assert not failed, failed
        assert {c.name for c in checks} >= {"rate /joint_states", "camera color", "camera depth", "robot_description",
                                            "controller /cmd_vel", "clock camera vs joints"}
        assert next(c for c in checks if c.name == "clock").detail.startswith("wall time")
    finally:
        for node in nodes:
            node.destroy_node()
        for host in hosts:
            host.close()
