"""ROS messages <-> numpy arrays, and the QoS profiles of the contract.

The one module that converts messages (the edge between the rclpy nodes and the pure cores). Every
``*_from_msg`` function validates what it reads and raises :class:`RejectedInput` with a reason a
person can act on; nodes log that reason, count it and never act on the message.
"""
from __future__ import annotations

import importlib
import math
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2, PointField

from bow_cloth_control.interface import Qos, Topic
from bow_cloth_control.task_frame import TaskFrame, TaskFrameError, task_frame


class RejectedInput(ValueError):
    """A message that must not be acted on; ``str(err)`` says why."""


class WrongFrame(RejectedInput):
    """A message whose ``header.frame_id`` is not the frame its reader works in."""


# --- QoS and types ------------------------------------------------------------------------------
_QOS = {
    Qos.STATE: QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST),
    Qos.COMMAND: QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST),
    Qos.SENSOR: QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST),
    Qos.LATCHED: QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST),
    Qos.CLOCK: QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST),
}


# The robot's side of a command topic queues like ros2_control's command controllers (they subscribe with
# rclcpp::SystemDefaultsQoS: keep last 10): commands from two publishers that arrive in the same instant are
# each validated and counted in order (the last one wins), not overwritten unseen in a one-deep queue.
DRIVER_COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)


def qos(topic: Topic) -> QoSProfile:
    """The QoS profile of a contract topic."""
    return _QOS[topic.qos]


def driver_qos(topic: Topic) -> QoSProfile:
    """The profile the robot (its driver, or the fake BOW) subscribes to a contract topic with: the topic's own,
    but a command topic's queue 10 deep (``DRIVER_COMMAND_QOS``). Compatible with every publisher's profile."""
    return DRIVER_COMMAND_QOS if topic.qos is Qos.COMMAND else qos(topic)


# A recorder must not lose what it was sent while its executor was busy: the topic's reliability and durability
# (so it matches every publisher) with a deep queue (a 240-Hz /clock fills 100 in 0.4 s of sim time). One-deep, a
# loaded run's recording kept 1000 of 1500 clock messages and a quarter fewer arm commands than were sent.
RECORDER_DEPTH = 100


def recorder_qos(topic: Topic) -> QoSProfile:
    """The profile a recorder subscribes to a contract topic with: the topic's own, ``RECORDER_DEPTH`` deep."""
    p = qos(topic)
    if p.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        return p
    return QoSProfile(depth=RECORDER_DEPTH, reliability=p.reliability, durability=p.durability,
                      history=HistoryPolicy.KEEP_LAST)


def msg_class(topic: Topic) -> type:
    """The Python message class of a contract topic (``'sensor_msgs/msg/Image'`` -> ``Image``)."""
    pkg, kind, name = topic.msg_type.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


# --- time ---------------------------------------------------------------------------------------
def time_msg(t_s: float) -> TimeMsg:
    """``builtin_interfaces/Time`` of a time in seconds (>= 0)."""
    ns = int(round(t_s * 1e9))
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_from_msg(stamp: TimeMsg) -> float:
    """Seconds of a ``builtin_interfaces/Time``."""
    return stamp.sec + stamp.nanosec * 1e-9


# --- images -------------------------------------------------------------------------------------
# encoding -> (numpy dtype, channels)
IMAGE_ENCODINGS = {
    "rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "mono8": (np.uint8, 1),
    "32FC1": (np.float32, 1), "16UC1": (np.uint16, 1),
}


def image_msg(array: np.ndarray, encoding: str, stamp: TimeMsg, frame_id: str) -> Image:
    """An ``Image`` from a (H, W[, C]) array; copies the pixels once with ``tobytes()``."""
    dtype, channels = IMAGE_ENCODINGS[encoding]
    array = np.ascontiguousarray(array, dtype=dtype)
    height, width = array.shape[:2]
    if array.size != height * width * channels:
        raise ValueError(f"array of shape {array.shape} does not fit encoding {encoding}")
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = height, width
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = width * channels * np.dtype(dtype).itemsize
    msg.data = array.tobytes()
    return msg


def image_from_msg(msg: Image, accept: Sequence[str] | None = None) -> np.ndarray:
    """The pixels of an ``Image`` as a read-only (H, W[, C]) array (no copy).

    Raises :class:`RejectedInput` for an unknown or unaccepted encoding, a big-endian image, or a
    ``step``/``data`` size that does not match ``width``, ``height`` and the encoding.
    """
    if msg.encoding not in IMAGE_ENCODINGS or (accept is not None and msg.encoding not in accept):
        allowed = sorted(accept if accept is not None else IMAGE_ENCODINGS)
        raise RejectedInput(f"image encoding '{msg.encoding}' not accepted (accepted: {', '.join(allowed)})")
    if msg.is_bigendian:
        raise RejectedInput("big-endian images are not supported")
    dtype, channels = IMAGE_ENCODINGS[msg.encoding]
    row = msg.width * channels * np.dtype(dtype).itemsize
    if msg.height == 0 or msg.width == 0:
        raise RejectedInput(f"empty image ({msg.width}x{msg.height})")
    if msg.step < row:
        raise RejectedInput(f"step {msg.step} < width*channels*itemsize = {row}")
    if len(msg.data) != msg.step * msg.height:
        raise RejectedInput(f"data has {len(msg.data)} bytes, step*height = {msg.step * msg.height}")
    buf = np.frombuffer(msg.data, dtype=np.uint8).reshape(msg.height, msg.step)[:, :row]
    shape = (msg.height, msg.width, channels) if channels > 1 else (msg.height, msg.width)
    return buf.view(dtype).reshape(shape)


def camera_info_msg(K: np.ndarray, width: int, height: int, stamp: TimeMsg, frame_id: str) -> CameraInfo:
    """``CameraInfo`` of an ideal pinhole camera (no distortion) with intrinsic matrix ``K`` (3, 3)."""
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = int(width), int(height)
    msg.distortion_model = "plumb_bob"
    msg.d = [0.0] * 5
    msg.k = [float(x) for x in np.asarray(K, dtype=float).reshape(9)]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    P = np.zeros((3, 4))
    P[:, :3] = K
    msg.p = [float(x) for x in P.reshape(12)]
    return msg


def intrinsics_from_msg(msg: CameraInfo) -> np.ndarray:
    """``K`` (3, 3) of a ``CameraInfo``; rejects a zero or non-finite focal length."""
    K = np.asarray(msg.k, dtype=float).reshape(3, 3)
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0 or K[2, 2] != 1.0:
        raise RejectedInput(f"implausible camera intrinsics K = {K.tolist()}")
    return K


# --- joints and commands ------------------------------------------------------------------------
def joint_state_msg(names: Sequence[str], position: np.ndarray, velocity: np.ndarray,
                    stamp: TimeMsg) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(x) for x in position]
    msg.velocity = [float(x) for x in velocity]
    return msg


def joint_positions_from_msg(msg: JointState, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities (n,) of ``names`` from a ``JointState`` (any order, extra joints ignored)."""
    index = {n: i for i, n in enumerate(msg.name)}
    missing = [n for n in names if n not in index]
    if missing:
        raise RejectedInput(f"joint_states lacks joints {missing}")
    if len(msg.position) != len(msg.name):
        raise RejectedInput(f"{len(msg.name)} names but {len(msg.position)} positions")
    sel = [index[n] for n in names]
    q = np.asarray(msg.position, dtype=float)[sel]
    qd = (np.asarray(msg.velocity, dtype=float)[sel] if len(msg.velocity) == len(msg.name)
          else np.zeros(len(names)))
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
        raise RejectedInput("joint_states holds NaN or inf")
    return q, qd


def velocity_array_from_msg(data: Sequence[float], n: int) -> np.ndarray:
    """A (n,) finite velocity vector from ``Float64MultiArray.data``."""
    u = np.asarray(data, dtype=float)
    if u.shape != (n,):
        raise RejectedInput(f"expected {n} values, got {u.size}")
    if not np.all(np.isfinite(u)):
        raise RejectedInput("command holds NaN or inf")
    return u


def named_velocities_from_msg(msg: JointState, order: Sequence[str]) -> np.ndarray:
    """A (len(order),) velocity vector from a named ``JointState`` command; unnamed joints get 0."""
    if len(msg.velocity) != len(msg.name) or not msg.name:
        raise RejectedInput(f"{len(msg.name)} names but {len(msg.velocity)} velocities")
    index = {n: i for i, n in enumerate(order)}
    unknown = [n for n in msg.name if n not in index]
    if unknown:
        raise RejectedInput(f"unknown joint names {unknown}")
    if len(set(msg.name)) != len(msg.name):
        raise RejectedInput("duplicate joint names")
    u = np.zeros(len(order))
    for name, v in zip(msg.name, msg.velocity):
        if not math.isfinite(v):
            raise RejectedInput(f"velocity of {name} is {v}")
        u[index[name]] = v
    return u


def base_velocity_from_twist(twist) -> tuple[float, float]:
    """(v [m/s], omega [rad/s]) of a unicycle command; rejects NaN and lateral/vertical components."""
    values = (twist.linear.x, twist.linear.y, twist.linear.z,
              twist.angular.x, twist.angular.y, twist.angular.z)
    if not all(math.isfinite(x) for x in values):
        raise RejectedInput("base command holds NaN or inf")
    if any(abs(x) > 1e-9 for x in values[1:5]):
        raise RejectedInput("a unicycle base takes only linear.x and angular.z; other components must be 0")
    return float(twist.linear.x), float(twist.angular.z)


# --- points and poses ---------------------------------------------------------------------------
def point_cloud_msg(points: np.ndarray, stamp: TimeMsg, frame_id: str, extra: dict | None = None):
    """``PointCloud2`` of points (n, 3) [m] with float32 fields x, y, z and one float32 field per ``extra``
    entry (name -> (n,) values); dense, little-endian, unordered (height 1)."""

    columns = [np.asarray(points, dtype=np.float32).reshape(-1, 3)]
    names = ["x", "y", "z"]
    for name, values in (extra or {}).items():
        columns.append(np.asarray(values, dtype=np.float32).reshape(-1, 1))
        names.append(name)
    data = np.ascontiguousarray(np.hstack(columns))
    msg = PointCloud2()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, data.shape[0]
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate(names)]
    msg.is_bigendian = False
    msg.point_step = 4 * len(names)
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = True
    msg.data = data.tobytes()
    return msg


def point_cloud_from_msg(msg) -> dict:
    """Field name -> (n,) float32 array of a dense float32 ``PointCloud2``."""

    if any(f.datatype != PointField.FLOAT32 or f.count != 1 for f in msg.fields):
        raise RejectedInput("only float32 point fields are supported")
    n = msg.width * msg.height
    if len(msg.data) != n * msg.point_step or msg.point_step % 4:
        raise RejectedInput(f"point cloud data has {len(msg.data)} bytes for {n} points of {msg.point_step}")
    table = np.frombuffer(msg.data, dtype=np.float32).reshape(n, msg.point_step // 4)
    return {f.name: table[:, f.offset // 4] for f in msg.fields}


def pose_msg(position: np.ndarray, quat_xyzw=(0.0, 0.0, 0.0, 1.0)):
    """``geometry_msgs/Pose`` of a position (3,) [m] and an (x, y, z, w) quaternion."""

    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in quat_xyzw)
    return pose


def yaw_quat_xyzw(yaw: float) -> tuple:
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def position_from_msg(pose) -> np.ndarray:
    """Position (3,) of a ``geometry_msgs/Pose``; rejects NaN/inf."""
    p = np.array([pose.position.x, pose.position.y, pose.position.z])
    if not np.all(np.isfinite(p)):
        raise RejectedInput("pose holds NaN or inf")
    return p


# --- node helpers ---------------------------------------------------------------------------------
def require_frame(msg, expected: str, what: str) -> None:
    """Raise :class:`WrongFrame` unless ``msg.header.frame_id`` is ``expected``.

    An empty frame_id is refused too: without TF nothing here can transform a pose or image, so one in an
    unknown frame would be read as if it were in ``expected`` (a silently wrong command).
    """
    frame_id = msg.header.frame_id
    if frame_id != expected:
        raise WrongFrame(f"{what} in frame '{frame_id}', expected '{expected}'")


def desired_frame_from_msgs(frame_msg, hands_msg) -> TaskFrame:
    """psi_R^d from the PoseStamped + PoseArray pair (the lookup's output, the task controller's input); raises
    RejectedInput on NaN, a non-unit quaternion, or a frame that is not the mid-point of its hands."""
    if len(hands_msg.poses) != 2:
        raise RejectedInput(f"desired_hands must hold 2 poses, got {len(hands_msg.poses)}")
    left, right = (position_from_msg(p) for p in hands_msg.poses)
    o = frame_msg.pose.orientation
    q = np.array([o.w, o.x, o.y, o.z])
    p = position_from_msg(frame_msg.pose)
    if not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 1e-3:
        raise RejectedInput("desired orientation is not a unit quaternion")
    try:
        implied = task_frame(left, right)
    except TaskFrameError as err:
        raise RejectedInput(f"desired hands: {err}") from None
    if np.linalg.norm(implied.p - p) > 1e-3:
        raise RejectedInput("desired frame position is not the mid-point of the desired hands")
    return TaskFrame(p, q / np.linalg.norm(q), implied.w)


class StampPair:
    """Pairs two message streams by header stamp (e.g. a frame and its hands): ``on_pair(a, b)`` is called
    once both messages of one stamp have arrived; an unmatched message is replaced by the next one."""

    def __init__(self, on_pair):
        self._on_pair = on_pair
        self._msgs = [None, None]

    def put(self, index: int, msg) -> None:
        self._msgs[index] = msg
        a, b = self._msgs
        if a is not None and b is not None and a.header.stamp == b.header.stamp:
            self._msgs = [None, None]
            self._on_pair(a, b)


def status_msg(name: str, hardware_id: str, level, message: str, values: dict, stamp):
    """A one-status ``DiagnosticArray``."""

    status = DiagnosticStatus(name=name, hardware_id=hardware_id, level=level, message=message)
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg
