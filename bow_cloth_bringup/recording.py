"""MCAP recording of a run, in rosbag2's layout: ``ros2msg`` schemas, ``cdr`` messages, log time = sim time.

:class:`McapRecorder` takes raw (serialized) messages from subscriptions on a node of the caller's and writes
them as they come (LZ4 chunks), so the recording costs no message conversion. The schemas are the
installed ``.msg`` definitions with their dependencies appended as rosbag2 writes them, so the file opens in
Foxglove, ``mcap`` tools and ``mcap_ros2``. :func:`check_recording` reads a file back and raises
:class:`RecordingError` on one that is truncated (no summary/footer: the writer never closed it) or unreadable.
"""
from __future__ import annotations

import math
import re
import threading
from dataclasses import dataclass
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from bow_cloth_bringup.tf_tree import TF_MESSAGE_TEXT, TF_MESSAGE_TYPE, RobotTf, base_transform, tf_message
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
              "uint32", "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


class RecordingError(RuntimeError):
    pass


def _msg_text(type_name: str) -> str:
    pkg, kind, name = type_name.split("/")
    return (Path(get_package_share_directory(pkg)) / kind / f"{name}.msg").read_text(encoding="utf-8")


def _field_types(text: str, pkg: str):
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        ftype, rest = line.split(None, 1)
        if re.match(r"^\w+\s*=", rest):
            continue  # a constant
        base = re.sub(r"\[.*\]$", "", ftype)
        base = re.sub(r"<=\d+$", "", base)
        if base in PRIMITIVES:
            continue
        if "/" not in base:
            base = f"{pkg}/{base}"
        p, n = base.split("/")[0], base.split("/")[-1]
        yield f"{p}/msg/{n}"


def message_definition(type_name: str, text: str | None = None) -> str:
    """The full ``ros2msg`` text of ``pkg/msg/Name``: its .msg (or ``text``, for a type whose package is not
    installed), then each dependency once, rosbag2-style."""
    main = _msg_text(type_name) if text is None else text
    seen, order, stack = {type_name}, [], [(type_name, main)]
    while stack:
        name, text = stack.pop(0)
        for dep in _field_types(text, name.split("/")[0]):
            if dep not in seen:
                seen.add(dep)
                dep_text = _msg_text(dep)
                order.append((dep, dep_text))
                stack.append((dep, dep_text))
    parts = [main.rstrip("\n")]
    for dep, text in order:
        pkg, _, n = dep.split("/")
        parts += [SEPARATOR, f"MSG: {pkg}/{n}", text.rstrip("\n")]
    return "\n".join(parts) + "\n"


class McapRecorder:
    """Record ``topics`` (interface ``Topic`` objects) seen by ``node`` into ``path``; thread-safe.

    With ``tf_rate`` > 0 (and ``/robot_description``, ``/joint_states`` and ``/odom`` among the topics) it also
    writes the robot's TF, as robot_state_publisher would publish it: ``/tf_static`` (the URDF's fixed joints)
    once the description arrives, ``/tf`` (``odom`` -> ``base_link`` and the moving joints) at ``tf_rate`` [Hz]
    of sim time from the joint states, so that a 3-D view draws the robot from the file alone."""

    def __init__(self, node, path: str | Path, topics, clock=None, tf_rate: float = 0.0):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, compression=CompressionType.LZ4)
        self._writer.start(profile="ros2", library="bow-cloth")
        self._lock = threading.Lock()
        self._clock = clock or node.get_clock()
        self.counts: dict[str, int] = {}
        self.closed = False
        self._subs = []
        for topic in topics:
            definition = message_definition(topic.msg_type).encode()
            schema = self._writer.register_schema(topic.msg_type, "ros2msg", definition)
            channel = self._writer.register_channel(topic.name, "cdr", schema)
            self.counts[topic.name] = 0
            cb = (lambda ch, name: lambda data: self._write(ch, name, data))(channel, topic.name)
            self._subs.append(node.create_subscription(ros_io.msg_class(topic), topic.relative, cb,
                                                       ros_io.recorder_qos(topic), raw=True))
        self._logger = node.get_logger()
        self._robot: RobotTf | None = None
        self._odom: bytes | None = None
        self._tf_period = int(1e9 / tf_rate) if tf_rate > 0 else 0
        self._next_tf = 0
        if self._tf_period:
            needed = {bow.ROBOT_DESCRIPTION.name, bow.JOINT_STATES.name, bow.ODOM.name}
            if not needed <= set(self.counts):
                raise ValueError(f"TF is made from {sorted(needed)}: record them too")
            definition = message_definition(TF_MESSAGE_TYPE, TF_MESSAGE_TEXT).encode()
            schema = self._writer.register_schema(TF_MESSAGE_TYPE, "ros2msg", definition)
            self._tf_channels = {name: self._writer.register_channel(name, "cdr", schema)
                                 for name in ("/tf", "/tf_static")}
            self.counts.update({"/tf": 0, "/tf_static": 0})

    def _write(self, channel: int, name: str, data: bytes) -> None:
        t = self._clock.now().nanoseconds
        with self._lock:
            if self.closed:
                return
            self._writer.add_message(channel, log_time=t, data=data, publish_time=t,
                                     sequence=self.counts[name])
            self.counts[name] += 1
        if self._tf_period:
            self._tf_from(name, data, t)

    def _tf_from(self, name: str, data: bytes, t: int) -> None:
        """Derive TF from a message just recorded (a bad robot description is logged, not fatal)."""
        if name == bow.ROBOT_DESCRIPTION.name:
            try:
                self._robot = RobotTf(deserialize_message(data, String).data)
            except Exception as err:  # urdf_parser_py raises whatever its XML parsing meets
                self._logger.error(f"recording: no TF, the robot description does not parse: {err}")
                return
            self._add("/tf_static", tf_message(self._robot.static(), t), t)
        elif name == bow.ODOM.name:
            self._odom = data
        elif name == bow.JOINT_STATES.name and self._robot is not None and self._odom is not None \
                and t >= self._next_tf:
            self._next_tf = t + self._tf_period
            js = deserialize_message(data, JointState)
            q = deserialize_message(self._odom, Odometry).pose.pose
            theta = 2.0 * math.atan2(q.orientation.z, q.orientation.w)
            transforms = [base_transform(q.position.x, q.position.y, theta)]
            transforms += self._robot.joints(js.name, js.position)
            self._add("/tf", tf_message(transforms, t), t)

    def _add(self, name: str, data: bytes, t: int) -> None:
        with self._lock:
            if self.closed:
                return
            self._writer.add_message(self._tf_channels[name], log_time=t, data=data, publish_time=t,
                                     sequence=self.counts[name])
            self.counts[name] += 1

    def close(self) -> None:
        """Write the summary and footer (idempotent); the file is complete only after this."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            self._writer.finish()
            self._file.close()


@dataclass
class RecordingInfo:
    path: str
    messages: int
    topics: dict  # name -> message count
    duration_s: float
    size_bytes: int


def check_recording(path: str | Path) -> RecordingInfo:
    """Read the recording's summary; raises RecordingError on a truncated or unreadable file."""

    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path}: no recording")
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except (McapError, ValueError, EOFError, OSError) as err:
        raise RecordingError(f"{path}: unreadable MCAP ({err}); truncated?") from None
    if summary is None or summary.statistics is None:
        raise RecordingError(f"{path}: no summary section: the recording was not closed (truncated)")
    st = summary.statistics
    topics = {summary.channels[c].topic: n for c, n in st.channel_message_counts.items()}
    for c in summary.channels.values():
        topics.setdefault(c.topic, 0)
    return RecordingInfo(str(path), st.message_count, topics, (st.message_end_time - st.message_start_time) * 1e-9,
                         path.stat().st_size)
