"""The Kinect bridge against a stand-in host serving a scene of known geometry and a known calibration."""
from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import spin_until
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from robot_standins import StandIn
from sensor_msgs.msg import CameraInfo, Image

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_robot_bridge.kinect_node import KinectBridge
from bow_robot_bridge.kinect_standin import PlaneScene
from bow_robot_bridge.registration import KinectCalibration


@pytest.fixture
def kinect(tmp_path):
    host = StandIn("kinect", "--calibration", str(tmp_path / "calib"))
    yield host, tmp_path / "calib"
    host.close()


def test_the_bridge_publishes_registered_depth_and_undistorted_colour(ros_context, kinect):
    host, calib_dir = kinect
    node = KinectBridge(context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=False), Parameter("kinect_url", value=host.url),
        Parameter("calibration_dir", value=str(calib_dir)), Parameter("rate", value=5.0)])
    probe = Node("probe", context=ros_context)
    got = {t.name: [] for t in (bow.COLOR_IMAGE, bow.DEPTH_IMAGE, bow.COLOR_INFO, bow.DEPTH_INFO)}
    for topic, kind in ((bow.COLOR_IMAGE, Image), (bow.DEPTH_IMAGE, Image), (bow.COLOR_INFO, CameraInfo),
                        (bow.DEPTH_INFO, CameraInfo)):
        probe.create_subscription(kind, topic.relative, got[topic.name].append, ros_io.qos(topic))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(probe)
    try:
        assert spin_until(ex, lambda: all(len(v) >= 2 for v in got.values()), 20.0)
        color, depth = got[bow.COLOR_IMAGE.name][-1], got[bow.DEPTH_IMAGE.name][-1]
        info = got[bow.DEPTH_INFO.name][-1]
        assert (color.width, color.height, color.encoding) == (480, 270, "rgb8")
        assert (depth.width, depth.height, depth.encoding) == (480, 270, "32FC1")
        assert color.header.frame_id == depth.header.frame_id == bow.FRAME_CAMERA_OPTICAL
        assert abs(ros_io.time_from_msg(depth.header.stamp) - time.time()) < 1.0
        K = ros_io.intrinsics_from_msg(info)
        # the depth at the pixels of the disc, against the scene's plane along those pixels' rays
        scene = PlaneScene(KinectCalibration.load(calib_dir))
        rgb = ros_io.image_from_msg(color)
        z = ros_io.image_from_msg(depth)
        disc = np.all(rgb == np.array(scene.disc_rgb), axis=2) & np.isfinite(z)
        assert disc.sum() > 100
        v, u = np.nonzero(disc)
        rays = np.column_stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones(len(u))])
        assert np.abs(z[disc] - scene.depth_along(rays)).max() < 0.002
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()


def test_a_lost_host_is_an_error_at_once_and_streaming_again_at_once(ros_context, kinect):
    """Streaming is said with the first frame; the host's service gone, the bridge's ERROR comes on /diagnostics
    at its next poll, not at its (here 30-s) period, for the task controller to hold on; the service back, OK
    with the first frame again."""
    host, calib_dir = kinect
    probe = Node("probe", context=ros_context)  # listening before the bridge exists: its first status comes once
    images, statuses = [], []
    probe.create_subscription(Image, bow.DEPTH_IMAGE.relative, images.append, ros_io.qos(bow.DEPTH_IMAGE))
    probe.create_subscription(DiagnosticArray, bow.DIAGNOSTICS.name,
                              lambda m: statuses.extend((time.monotonic(), s) for s in m.status
                                                        if s.name == "kinect: Kinect bridge"),
                              ros_io.qos(bow.DIAGNOSTICS))
    node = KinectBridge(context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=False), Parameter("kinect_url", value=host.url),
        Parameter("calibration_dir", value=str(calib_dir)), Parameter("rate", value=10.0),
        Parameter("diagnostics_period", value=30.0), Parameter("reconnect_min", value=0.2)])
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(probe)
    try:
        assert spin_until(ex, lambda: len(images) >= 2, 20.0)
        assert spin_until(ex, lambda: any(s.level != DiagnosticStatus.ERROR for _, s in statuses), 1.0), \
            "streaming was not said with the first frame"
        statuses.clear()
        host.say("down")
        t_down = time.monotonic()
        assert spin_until(ex, lambda: any(s.level == DiagnosticStatus.ERROR for _, s in statuses), 5.0)
        t_error, error = next((t, s) for t, s in statuses if s.level == DiagnosticStatus.ERROR)
        assert t_error - t_down < 2.0, "the error waited for the diagnostics period"
        assert host.url in error.message
        statuses.clear()
        host.say("up")
        assert spin_until(ex, lambda: any(s.level != DiagnosticStatus.ERROR for _, s in statuses), 20.0)
        assert node.link.connected
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()
