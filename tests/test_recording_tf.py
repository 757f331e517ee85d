"""The recording's TF: decoded with the standard MCAP ROS 2 decoder (``mcap_ros2``), the transforms from
``odom`` through the URDF's joints put the grippers where the robot's forward kinematics does."""
from __future__ import annotations

import numpy as np
from conftest import spin_until
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
from rclpy.node import Node
from scipy.spatial.transform import Rotation
from std_msgs.msg import String
from urdf_parser_py.urdf import URDF

from bow_cloth_bringup.recording import McapRecorder
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.kinematics import BowKinematics
from bow_cloth_control.resources import urdf_path
from bow_sim_bridge.fake_bow_node import CARRY_ARMS


def _record(ros_context, path, q: np.ndarray, base: tuple[float, float, float]) -> None:
    """A robot description, one odometry and one joint state (arms at ``q`` (14,), head at 0.3 rad) recorded."""
    ex = LeanExecutor(context=ros_context)
    robot, monitor = Node("robot", context=ros_context), Node("monitor", context=ros_context)
    topics = [bow.ROBOT_DESCRIPTION, bow.JOINT_STATES, bow.ODOM]
    recorder = McapRecorder(monitor, path, topics, tf_rate=30.0)
    pubs = {t.name: robot.create_publisher(ros_io.msg_class(t), t.name, ros_io.qos(t)) for t in topics}
    for n in (robot, monitor):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), 10.0)
        pubs[bow.ROBOT_DESCRIPTION.name].publish(String(data=urdf_path().read_text()))
        odom = Odometry()
        odom.header.frame_id, odom.child_frame_id = bow.FRAME_ODOM, bow.FRAME_BASE
        odom.pose.pose.position.x, odom.pose.pose.position.y = base[0], base[1]
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = np.sin(base[2] / 2), np.cos(base[2] / 2)
        pubs[bow.ODOM.name].publish(odom)
        assert spin_until(ex, lambda: recorder.counts["/tf_static"] == 1 and recorder.counts[bow.ODOM.name], 5.0)
        names = bow.JOINT_STATE_NAMES
        positions = np.append(q, 0.3)  # arms, then the head pan
        pubs[bow.JOINT_STATES.name].publish(ros_io.joint_state_msg(names, positions, np.zeros(len(names)),
                                                                   ros_io.time_msg(1.0)))
        assert spin_until(ex, lambda: recorder.counts["/tf"] == 1, 5.0)
    finally:
        recorder.close()
        for n in (robot, monitor):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()


def _tree(path) -> dict:
    """child -> (parent, T (4, 4)) from the recording's /tf_static and last /tf, decoded by mcap_ros2."""
    tree = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=["/tf_static", "/tf"], log_time_order=True):
            for t in msg.transforms:
                T = np.eye(4)
                r, p = t.transform.rotation, t.transform.translation
                T[:3, :3] = Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix()
                T[:3, 3] = [p.x, p.y, p.z]
                tree[t.child_frame_id] = (t.header.frame_id, T)
    return tree


def _in_odom(tree: dict, frame: str) -> np.ndarray:
    T = np.eye(4)
    while frame != bow.FRAME_ODOM:
        parent, T_parent_frame = tree[frame]
        T, frame = T_parent_frame @ T, parent
    return T


def test_recorded_tf_puts_the_grippers_where_forward_kinematics_does(ros_context, tmp_path):
    rng = np.random.default_rng(3)
    q = np.array(CARRY_ARMS) + rng.uniform(-0.3, 0.3, 14)
    base = (0.7, -0.4, 0.9)
    _record(ros_context, tmp_path / "tf.mcap", q, base)
    tree = _tree(tmp_path / "tf.mcap")
    links = {link.name for link in URDF.from_xml_file(str(urdf_path())).links}
    assert set(tree) | {bow.FRAME_ODOM} == links | {bow.FRAME_ODOM}  # every link, each reachable from odom
    (R_l, p_l, _), (R_r, p_r, _) = BowKinematics().grippers(q, base)
    for link, R, p in ((bow.LINK_LEFT_GRIPPER, R_l, p_l), (bow.LINK_RIGHT_GRIPPER, R_r, p_r)):
        T = _in_odom(tree, link)
        np.testing.assert_allclose(T[:3, 3], p, atol=1e-9)
        np.testing.assert_allclose(T[:3, :3], R, atol=1e-9)
