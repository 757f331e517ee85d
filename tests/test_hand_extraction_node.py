"""The hand-extraction node: against the fake BOW's rendered person, and against synthetic frames
with bad input and a glove leaving the view."""
from __future__ import annotations

import general_robotics_toolbox as rox
import numpy as np
import pytest
from conftest import spin_until
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image
from synthetic import GREEN, PURPLE, K, frame

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.kinematics import HeadCamera
from bow_cloth_control.task_frame import task_frame
from bow_cloth_perception.hand_extraction_node import HandExtraction
from bow_sim_bridge.fake_bow_node import FakeBow


class Listener(Node):
    def __init__(self, context):
        super().__init__("listener", context=context)
        self.hands, self.frames, self.truth, self.diag, self.no_hands = [], [], [], [], []
        for topic, store in ((bow.HUMAN_HANDS, self.hands), (bow.HUMAN_TASK_FRAME, self.frames),
                             (bow.GT_HANDS, self.truth), (bow.DIAGNOSTICS, self.diag), (bow.NO_HANDS, self.no_hands)):
            self.create_subscription(ros_io.msg_class(topic), topic.name, store.append, ros_io.qos(topic))


@pytest.fixture
def executor(ros_context):
    ex = LeanExecutor(context=ros_context)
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


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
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


def camera_pose(base=(0.0, 0.0, 0.0), pan: float = 0.0) -> np.ndarray:
    """T_odom_camera (4, 4) of a base pose (x [m], y [m], theta [rad]) and head pan [rad]."""
    x, y, theta = base
    T_odom_base = np.eye(4)
    T_odom_base[:2, :2] = [[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]]
    T_odom_base[:2, 3] = x, y
    return T_odom_base @ HeadCamera().T_base_camera(pan)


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
        """Robot state, camera_info and an image pair, all stamped 1/15 s after the last; the base at the origin."""
        self.t += 1 / 15
        self.state(self.t)
        self.send_info(self.t)
        self.images(self.t, spheres_odom, colour_encoding=colour_encoding, depth_encoding=depth_encoding,
                    crop_depth=crop_depth)

    def state(self, t: float, base=(0.0, 0.0, 0.0), pan: float = 0.0) -> None:
        """/odom and /joint_states stamped ``t`` [s]: base (x, y, theta), head pan [rad]."""
        stamp = ros_io.time_msg(t)
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, bow.FRAME_ODOM, bow.FRAME_BASE
        odom.pose.pose.position.x, odom.pose.pose.position.y = float(base[0]), float(base[1])
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = np.sin(base[2] / 2), np.cos(base[2] / 2)
        self.odom.publish(odom)
        q = np.zeros(len(bow.JOINT_STATE_NAMES))
        q[bow.JOINT_STATE_NAMES.index(bow.HEAD_JOINT)] = pan
        self.joints.publish(ros_io.joint_state_msg(bow.JOINT_STATE_NAMES, q, np.zeros_like(q), stamp))

    def send_info(self, t: float, size=(640, 480), frame_id=bow.FRAME_CAMERA_OPTICAL) -> None:
        self.info.publish(ros_io.camera_info_msg(K, *size, ros_io.time_msg(t), frame_id))

    def images(self, t: float, spheres_odom, base=(0.0, 0.0, 0.0), pan: float = 0.0, colour_encoding="rgb8",
               depth_encoding="32FC1", crop_depth=False, colour_frame=bow.FRAME_CAMERA_OPTICAL,
               depth_frame=bow.FRAME_CAMERA_OPTICAL, depth_dt: float = 0.0, colour=True, depth=True) -> None:
        """A colour image stamped ``t`` and a depth image stamped ``t + depth_dt`` [s] of spheres given in odom,
        seen from the camera at base pose ``base`` and head pan ``pan``."""
        T = camera_pose(base, pan)
        spheres = [(T[:3, :3].T @ (c - T[:3, 3]), r, col) for c, r, col in spheres_odom]
        rgb, d = frame(spheres)
        if colour_encoding == "bgr8":
            rgb = rgb[:, :, ::-1]
        if depth_encoding == "16UC1":
            d = np.where(np.isfinite(d), np.round(d * 1000), 0).astype(np.uint16)
        if crop_depth:
            d = d[:-2]
        if colour:
            pixels = rgb if colour_encoding != "mono8" else rgb[:, :, 0]
            self.colour.publish(ros_io.image_msg(pixels, colour_encoding, ros_io.time_msg(t), colour_frame))
        if depth:
            self.depth.publish(ros_io.image_msg(d, depth_encoding, ros_io.time_msg(t + depth_dt), depth_frame))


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
    image = Image(height=240, width=320, encoding="yuv422", step=640, data=bytes(240 * 640))
    image.header.frame_id = bow.FRAME_CAMERA_OPTICAL
    cam.colour.publish(image)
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


def turning_hands(t: float, deg_s: float):
    """(left, right) [m] of a person 0.35 m behind LEFT/RIGHT's midpoint, turning in place at ``deg_s`` from t 0."""
    axis = (LEFT + RIGHT) / 2 + np.array([0.35, 0.0, 0.0])
    a = np.radians(deg_s) * t
    R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    return [axis + R @ (p - axis) for p in (LEFT, RIGHT)]


@pytest.mark.parametrize("pair_turn_window", [0.0, 1.0])
def test_a_hidden_glove_turns_with_the_person(ros_context, executor, pair_turn_window):
    """The person turns in place at 20 deg/s; after 1.5 s their right glove is hidden for 1 s. With the turn window
    the placed right hand follows the true one (within a fitted rate's error); kept fixed, it misses by the chord of
    the turn since the glove was last seen."""
    ex, add = executor
    node = add(HandExtraction(context=ros_context, parameter_overrides=[
        Parameter("pair_turn_window", value=pair_turn_window)]))
    cam = add(Camera(ros_context))
    listener = add(Listener(ros_context))
    assert spin_until(ex, lambda: cam.colour.get_subscription_count() > 0, 10.0)
    t_hidden = 1.5  # [s] the right glove's last frame before it is hidden
    while cam.t < t_hidden + 1.0 - 1e-9:
        left, right = turning_hands(cam.t + 1 / 15, 20.0)
        cam.send([(left, 0.045, GREEN)] + ([(right, 0.045, PURPLE)] if cam.t + 1 / 15 <= t_hidden + 1e-9 else []))
        spin_until(ex, lambda: False, 0.03)
    assert spin_until(ex, lambda: listener.hands and ros_io.time_from_msg(listener.hands[-1].header.stamp)
                      >= cam.t - 1e-6, 5.0)
    t = ros_io.time_from_msg(listener.hands[-1].header.stamp)
    truth = turning_hands(t, 20.0)[1]
    placed = ros_io.position_from_msg(listener.hands[-1].poses[1])
    assert node.counts["paired"] >= 5  # after the filter has bridged max_dropout (0.5 s)
    if pair_turn_window == 0.0:  # the offset of the last frame both were seen in
        t_pair = max(s for s in np.arange(1, 40) / 15 if s <= t_hidden + 1e-9)
        left_then, right_then = turning_hands(t_pair, 20.0)
        kept = ros_io.position_from_msg(listener.hands[-1].poses[0]) + (right_then - left_then)
        assert np.linalg.norm(placed - kept) < 0.01
        assert np.linalg.norm(placed - truth) > 0.1
    else:
        assert np.linalg.norm(placed - truth) < 0.03


GLOVES = [(LEFT, 0.045, GREEN), (RIGHT, 0.045, PURPLE)]


def _bench(ros_context, executor, **params):
    """A hand-extraction node (parameters ``params``), a synthetic camera and a listener, all connected."""
    ex, add = executor
    node = add(HandExtraction(context=ros_context,
                              parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]))
    cam = add(Camera(ros_context))
    listener = add(Listener(ros_context))
    pubs = (cam.colour, cam.depth, cam.info, cam.odom, cam.joints)
    assert spin_until(ex, lambda: all(p.get_subscription_count() > 0 for p in pubs)
                      and node.pub_hands.get_subscription_count() > 0
                      and node.pub_no_hands.get_subscription_count() > 0, 10.0)
    return ex, node, cam, listener


def _prime(ex, node, cam, times, motion=lambda t: ((0.0, 0.0, 0.0), 0.0), info_size=(640, 480)):
    """Robot state at ``times`` [s] (``motion(t)`` -> (base, pan)) and a camera_info, all received."""
    for k, t in enumerate(times):  # one at a time: the state topics queue only 10
        cam.state(t, *motion(t))
        assert spin_until(ex, lambda: len(node.odom.items) == len(node.head_pan.items) == k + 1, 5.0)
    cam.send_info(times[0], size=info_size)
    assert spin_until(ex, lambda: node._info is not None and node._info.width == info_size[0], 5.0)


def _positions(msg):
    return [ros_io.position_from_msg(p) for p in msg.poses]


def _moving(t: float):
    """The base drives and turns and the head pans, linearly in time from t = 1 s (interpolation is exact)."""
    dt = t - 1.0
    return (0.4 * dt, 0.1 * dt, 0.3 * dt), -0.2 * dt


def test_camera_pose_is_the_one_at_the_image_stamp(ros_context, executor):
    """An image stamped in the past is placed in odom with the base and head pose of its own time, not the
    latest one: the hands come out where they are in the world."""
    ex, node, cam, listener = _bench(ros_context, executor)
    _prime(ex, node, cam, [1.0 + 0.1 * k for k in range(11)], _moving)  # state up to 2.0 s
    t_image = 1.35  # between two state samples, 0.65 s before the newest
    cam.images(t_image, GLOVES, *_moving(t_image))
    assert spin_until(ex, lambda: listener.hands, 5.0)
    msg = listener.hands[-1]
    assert ros_io.time_from_msg(msg.header.stamp) == pytest.approx(t_image)
    left, right = _positions(msg)
    assert np.linalg.norm(left - LEFT) < 5e-3 and np.linalg.norm(right - RIGHT) < 5e-3
    # the test tells the two apart: the newest pose would put the hands far from where they are
    T_then, T_now = camera_pose(*_moving(t_image)), camera_pose(*_moving(2.0))
    seen = T_then[:3, :3].T @ (LEFT - T_then[:3, 3])
    assert np.linalg.norm(T_now[:3, :3] @ seen + T_now[:3, 3] - LEFT) > 0.2


def test_camera_info_of_another_size_is_rejected(ros_context, executor):
    ex, node, cam, listener = _bench(ros_context, executor)
    _prime(ex, node, cam, [1.0, 1.1, 1.2], info_size=(320, 240))
    before = node.counts["rejected"]
    cam.images(1.0, GLOVES)  # 640 x 480
    assert spin_until(ex, lambda: node.counts["rejected"] == before + 1, 5.0)
    assert "camera_info 320x240, image 640x480" in node.last_reason
    spin_until(ex, lambda: False, 0.2)
    assert not listener.hands and node.counts["published"] == 0
    cam.send_info(1.1)  # the image's size: used
    assert spin_until(ex, lambda: node._info.width == 640, 5.0)
    cam.images(1.1, GLOVES)
    assert spin_until(ex, lambda: listener.hands, 5.0)
    assert node.counts["rejected"] == before + 1
    left, right = _positions(listener.hands[-1])
    assert np.linalg.norm(left - LEFT) < 5e-3 and np.linalg.norm(right - RIGHT) < 5e-3


def test_images_before_the_first_camera_info_wait_for_it(ros_context, executor):
    """One process's executor may take a frame's images before its camera_info (published first): the frame waits
    and is placed once the camera_info comes, instead of being rejected (the camera's first frame was lost so)."""
    ex, node, cam, listener = _bench(ros_context, executor)
    for k, t in enumerate((1.0, 1.1, 1.2)):
        cam.state(t, *_moving(t))
        assert spin_until(ex, lambda: len(node.odom.items) == k + 1, 5.0)
    cam.images(1.1, GLOVES, *_moving(1.1))
    assert spin_until(ex, lambda: len(node._colour) == 1 and len(node._depth) == 1, 5.0)
    spin_until(ex, lambda: False, 0.2)
    assert not listener.hands and node.counts["rejected"] == 0 and node.counts["frames"] == 0
    cam.send_info(1.1)
    assert spin_until(ex, lambda: listener.hands, 5.0)
    assert ros_io.time_from_msg(listener.hands[0].header.stamp) == pytest.approx(1.1)
    left, right = _positions(listener.hands[0])
    assert np.linalg.norm(left - LEFT) < 5e-3 and np.linalg.norm(right - RIGHT) < 5e-3
    assert node.counts["rejected"] == 0 and not node._colour and not node._depth


def test_colour_and_depth_pair_only_within_sync_slop(ros_context, executor):
    ex, node, cam, listener = _bench(ros_context, executor, sync_slop=0.02)
    _prime(ex, node, cam, [1.0 + 0.05 * k for k in range(7)])
    cam.images(1.0, GLOVES, depth_dt=0.015)  # within the slop: a pair, stamped with the colour image
    assert spin_until(ex, lambda: len(listener.hands) == 1, 5.0)
    assert ros_io.time_from_msg(listener.hands[0].header.stamp) == pytest.approx(1.0)
    assert node.counts["frames"] == 1 and node.counts["unpaired"] == 0
    cam.images(1.1, GLOVES, depth_dt=-0.025)  # outside it: both wait, unpaired
    assert spin_until(ex, lambda: len(node._colour) == 1 and len(node._depth) == 1, 5.0)
    spin_until(ex, lambda: False, 0.2)
    assert node.counts["frames"] == 1 and len(listener.hands) == 1
    cam.images(1.2, GLOVES)  # the next pair is processed; the two older images are dropped, counted
    assert spin_until(ex, lambda: len(listener.hands) == 2, 5.0)
    assert ros_io.time_from_msg(listener.hands[1].header.stamp) == pytest.approx(1.2)
    assert node.counts["frames"] == 2 and node.counts["unpaired"] == 2
    assert not node._colour and not node._depth


def test_images_and_camera_info_in_another_frame_are_rejected(ros_context, executor):
    ex, node, cam, listener = _bench(ros_context, executor, diagnostics_period=0.1)
    _prime(ex, node, cam, [1.0 + 0.1 * k for k in range(5)])
    expected = f"expected '{bow.FRAME_CAMERA_OPTICAL}'"
    cam.images(1.0, GLOVES, colour_frame="cam")
    assert spin_until(ex, lambda: node.counts["wrong_frame"] == 1, 5.0)
    assert f"colour image in frame 'cam', {expected}" in node.last_reason
    cam.images(1.1, GLOVES, depth_frame="")  # no frame at all is no better
    assert spin_until(ex, lambda: node.counts["wrong_frame"] == 2, 5.0)
    assert f"depth image in frame '', {expected}" in node.last_reason
    # a camera_info in another frame is not used: this one's size would make the next images fail
    cam.send_info(1.2, size=(320, 240), frame_id="head_camera_link")
    assert spin_until(ex, lambda: node.counts["wrong_frame"] == 3, 5.0)
    assert "camera_info in frame 'head_camera_link'" in node.last_reason
    spin_until(ex, lambda: False, 0.2)
    assert node.counts["frames"] == 0 and not listener.hands and node.counts["rejected"] == 3
    cam.images(1.3, GLOVES)  # the camera's frame: accepted, with the last good camera_info
    assert spin_until(ex, lambda: listener.hands, 5.0)
    left, right = _positions(listener.hands[-1])
    assert np.linalg.norm(left - LEFT) < 5e-3 and np.linalg.norm(right - RIGHT) < 5e-3
    assert node.counts["rejected"] == 3 and node.counts["unpaired"] == 2  # the partners of the rejected two

    def reported():
        values = {kv.key: kv.value for m in listener.diag[-1:] for kv in m.status[0].values}
        return values.get("wrong_frame") == "3"
    assert spin_until(ex, reported, 5.0)


def test_each_frame_gives_its_hands_or_says_it_gave_none(ros_context, executor):
    """Every matched pair ends in /human/hands or in /human/no_hands with its stamp, never both: both gloves in
    view, then none (bridged for max_dropout, then lost: no hands, and pair_timeout 0 places none), then a pair
    rejected for its sizes."""
    ex, node, cam, listener = _bench(ros_context, executor, max_dropout=0.2, pair_timeout=0.0)
    _prime(ex, node, cam, [0.0])

    def send(gloves, **kwargs) -> float:
        done = len(listener.hands) + len(listener.no_hands)
        cam.send(gloves, **kwargs)
        assert spin_until(ex, lambda: len(listener.hands) + len(listener.no_hands) > done, 5.0), cam.t
        return cam.t
    seen = [send(GLOVES) for _ in range(3)]
    unseen = [send([]) for _ in range(8)]
    rejected = send(GLOVES, crop_depth=True)
    spin_until(ex, lambda: False, 0.1)  # anything more would come now
    def us(times):  # [s] to whole microseconds: a stamp's nanoseconds round the sent time
        return [round(t * 1e6) for t in times]
    seen, unseen, rejected = us(seen), us(unseen), us([rejected])
    hands = us(ros_io.time_from_msg(m.header.stamp) for m in listener.hands)
    none = us(ros_io.time_from_msg(m.stamp) for m in listener.no_hands)
    assert sorted(hands + none) == seen + unseen + rejected  # each frame once
    assert hands[:3] == seen and set(hands) <= set(seen + unseen[:4])  # bridged at most 0.2 s
    assert none[-5:] == unseen[-4:] + rejected
    assert all(m.frame_id == bow.FRAME_CAMERA_OPTICAL for m in listener.no_hands)
    assert node.counts["no_hands"] == len(none)
