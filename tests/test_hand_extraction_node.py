"""The hand-extraction node: against the fake BOW's rendered person, and against synthetic frames
with bad input and a glove leaving the view."""
from __future__ import annotations

import general_robotics_toolbox as rox
import numpy as np
import pytest
from conftest import spin_until
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image
from synthetic import GREEN, PURPLE, K, frame

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.kinematics import HeadCamera
from bow_cloth_control.task_frame import task_frame
from bow_cloth_perception.hand_extraction_node import HandExtraction
from bow_sim_bridge.fake_bow_node import FakeBow


class Listener(Node):
    def __init__(self, context):
        super().__init__("listener", context=context)
        self.hands, self.frames, self.truth, self.diag = [], [], [], []
        for topic, store in ((bow.HUMAN_HANDS, self.hands), (bow.HUMAN_TASK_FRAME, self.frames),
                             (bow.GT_HANDS, self.truth), (bow.DIAGNOSTICS, self.diag)):
            self.create_subscription(ros_io.msg_class(topic), topic.name, store.append, ros_io.qos(topic))


@pytest.fixture
def executor(ros_context):
    ex = SingleThreadedExecutor(context=ros_context)
    nodes = []

    def add(node):
        ex.add_node(node)
        nodes.append(node)
        return node

    yield ex, add
    for node in reversed(nodes):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()


def test_hands_and_task_frame_match_the_fake_bows_ground_truth(ros_context, executor):
    ex, add = executor
    sim = add(FakeBow(context=ros_context, parameter_overrides=[
        Parameter("real_time_factor", value=0.0), Parameter("person_path", value="backwards_turn"),
        Parameter("person_start_delay", value=0.5), Parameter("cloth_rate", value=120.0)]))
    add(HandExtraction(context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)]))
    listener = add(Listener(ros_context))
    assert spin_until(ex, lambda: len(listener.hands) >= 30, 120.0), "no hands published"
    sim.stop()
    truth = {ros_io.time_from_msg(m.header.stamp): m for m in listener.truth}
    frames = {ros_io.time_from_msg(m.header.stamp): m for m in listener.frames}
    errors, frame_errors = [], []
    matched = [m for m in listener.hands if ros_io.time_from_msg(m.header.stamp) in truth.keys() & frames.keys()]
    assert len(matched) >= 25
    for msg in matched:
        t = ros_io.time_from_msg(msg.header.stamp)
        gt = [ros_io.position_from_msg(p) for p in truth[t].poses]
        est = [ros_io.position_from_msg(p) for p in msg.poses]
        errors += [np.linalg.norm(e - g) for e, g in zip(est, gt)]
        f_gt, f = task_frame(*gt), frames[t]
        q = f.pose.orientation
        R = rox.q2R(np.array([q.w, q.x, q.y, q.z]))
        angle = np.degrees(np.arccos(np.clip((np.trace(f_gt.R.T @ R) - 1) / 2, -1, 1)))
        frame_errors.append((np.linalg.norm(ros_io.position_from_msg(f.pose) - f_gt.p), angle,
                             abs(np.linalg.norm(est[0] - est[1]) - f_gt.w)))
    print(f"hand error RMS {np.sqrt(np.mean(np.square(errors))) * 1e3:.1f} mm over {len(matched)} frames")
    assert np.sqrt(np.mean(np.square(errors))) < 0.010
    position, angle, width = np.max(frame_errors, axis=0)
    assert position < 0.010 and angle < 2.0 and width < 0.010


class Camera(Node):
    """Publishes synthetic frames with the robot state that goes with them."""

    def __init__(self, context):
        super().__init__("synthetic_camera", context=context)
        def p(topic):
            return self.create_publisher(ros_io.msg_class(topic), topic.name, ros_io.qos(topic))
        self.colour, self.depth, self.info = p(bow.COLOR_IMAGE), p(bow.DEPTH_IMAGE), p(bow.COLOR_INFO)
        self.odom, self.joints = p(bow.ODOM), p(bow.JOINT_STATES)
        self.t = 0.0

    def send(self, spheres_odom, colour_encoding="rgb8", depth_encoding="32FC1", crop_depth=False):
        self.t += 1 / 15
        stamp = ros_io.time_msg(self.t)
        odom = Odometry()
        odom.header.stamp = stamp
        odom.pose.pose.orientation.w = 1.0
        self.odom.publish(odom)
        self.joints.publish(ros_io.joint_state_msg(bow.JOINT_STATE_NAMES, np.zeros(15), np.zeros(15), stamp))
        T = HeadCamera().T_base_camera(0.0)  # the base stays at the odom origin
        spheres = [(T[:3, :3].T @ (c - T[:3, 3]), r, col) for c, r, col in spheres_odom]
        rgb, depth = frame(spheres)
        if colour_encoding == "bgr8":
            rgb = rgb[:, :, ::-1]
        if depth_encoding == "16UC1":
            depth = np.where(np.isfinite(depth), np.round(depth * 1000), 0).astype(np.uint16)
        if crop_depth:
            depth = depth[:-2]
        self.info.publish(ros_io.camera_info_msg(K, 640, 480, stamp, bow.FRAME_CAMERA_OPTICAL))
        enc = {"rgb8": "rgb8", "bgr8": "bgr8", "mono8": "mono8"}[colour_encoding]
        self.colour.publish(ros_io.image_msg(rgb if enc != "mono8" else rgb[:, :, 0], enc, stamp, "cam"))
        self.depth.publish(ros_io.image_msg(depth, depth_encoding, stamp, "cam"))


LEFT, RIGHT = np.array([1.4, -0.2, 0.85]), np.array([1.4, 0.2, 0.85])  # the person's hands, facing the robot


def test_bad_input_is_rejected_and_counted(ros_context, executor):
    ex, add = executor
    node = add(HandExtraction(context=ros_context))
    cam = add(Camera(ros_context))
    listener = add(Listener(ros_context))
    assert spin_until(ex, lambda: cam.colour.get_subscription_count() > 0, 10.0)
    gloves = [(LEFT, 0.045, GREEN), (RIGHT, 0.045, PURPLE)]
    for kwargs, reason in [({"colour_encoding": "mono8"}, "encoding 'mono8' not accepted"),
                           ({"crop_depth": True}, "sizes differ")]:
        before = node.counts["rejected"]
        cam.send(gloves, **kwargs)
        assert spin_until(ex, lambda: node.counts["rejected"] > before, 5.0)
        assert reason in node.last_reason
    # an image in an unknown encoding with no depth image of its time: rejected on arrival, not left unpaired
    before = node.counts["rejected"]
    cam.colour.publish(Image(height=240, width=320, encoding="yuv422", step=640, data=bytes(240 * 640)))
    assert spin_until(ex, lambda: node.counts["rejected"] > before, 5.0)
    assert "encoding 'yuv422' not accepted" in node.last_reason
    assert not listener.hands
    # bgr8 colour with 16UC1 depth in millimetres is fine
    for _ in range(3):
        cam.send(gloves, colour_encoding="bgr8", depth_encoding="16UC1")
        spin_until(ex, lambda: False, 0.05)
    assert spin_until(ex, lambda: len(listener.hands) >= 2, 5.0)
    est = [ros_io.position_from_msg(p) for p in listener.hands[-1].poses]
    assert np.linalg.norm(est[0] - LEFT) < 5e-3 and np.linalg.norm(est[1] - RIGHT) < 5e-3


@pytest.mark.parametrize("pair_timeout", [0.0, 3.0])
def test_a_glove_leaving_the_view_is_reported_lost(ros_context, executor, pair_timeout):
    """Lost after max_dropout; without pairing nothing more is published, with it the hidden hand keeps its
    last seen offset from the tracked one (the gloves here stand still: it is exactly where it was)."""
    ex, add = executor
    node = add(HandExtraction(context=ros_context, parameter_overrides=[
        Parameter("max_dropout", value=0.3), Parameter("diagnostics_period", value=0.1),
        Parameter("pair_timeout", value=pair_timeout)]))
    cam = add(Camera(ros_context))
    listener = add(Listener(ros_context))
    assert spin_until(ex, lambda: cam.colour.get_subscription_count() > 0, 10.0)
    for _ in range(10):
        cam.send([(LEFT, 0.045, GREEN), (RIGHT, 0.045, PURPLE)])
        spin_until(ex, lambda: False, 0.03)
    assert spin_until(ex, lambda: len(listener.hands) >= 5, 5.0)
    published = len(listener.hands)
    for k in range(10):  # the right glove is gone: bridged for 0.3 s (4 frames), then lost
        cam.send([(LEFT, 0.045, GREEN)])
        spin_until(ex, lambda: False, 0.03)
    spin_until(ex, lambda: False, 0.3)
    if pair_timeout == 0.0:
        assert 1 <= len(listener.hands) - published <= 5
    else:
        assert len(listener.hands) - published >= 8 and node.counts["paired"] >= 4
        est = [ros_io.position_from_msg(p) for p in listener.hands[-1].poses]
        assert np.linalg.norm(est[0] - LEFT) < 5e-3 and np.linalg.norm(est[1] - RIGHT) < 5e-3
    assert not node.tracks["right"].tracking and node.tracks["left"].tracking
    status = listener.diag[-1].status[0]
    assert "hand lost: right" in status.message and status.level == status.WARN
