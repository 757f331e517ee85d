"""MCAP recording of a run, in rosbag2's layout: ``ros2msg`` schemas, ``cdr`` messages, log time = sim time.

:class:`McapRecorder` takes raw (serialized) messages from subscriptions on a node of the caller's and writes
them as they come (LZ4 chunks), so the recording costs no message conversion. The schemas are the
installed ``.msg`` definitions with their dependencies appended as rosbag2 writes them, so the file opens in
Foxglove, ``mcap`` tools and ``mcap_ros2``. :func:`check_recording` reads a file back and raises
:class:`RecordingError` on one that is truncated (no summary/footer: the writer never closed it) or unreadable.
"""
from __future__ import annotations

import re
import threading
from dataclasses import dataclass
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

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


def message_definition(type_name: str) -> str:
    """The full ``ros2msg`` text of ``pkg/msg/Name``: its .msg, then each dependency once, rosbag2-style."""
    main = _msg_text(type_name)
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
    """Record ``topics`` (interface ``Topic`` objects) seen by ``node`` into ``path``; thread-safe."""

    def __init__(self, node, path: str | Path, topics, clock=None):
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
            self._subs.append(node.create_subscription(ros_io.msg_class(topic), topic.name, cb,
                                                       ros_io.qos(topic), raw=True))

    def _write(self, channel: int, name: str, data: bytes) -> None:
        t = self._clock.now().nanoseconds
        with self._lock:
            if self.closed:
                return
            self._writer.add_message(channel, log_time=t, data=data, publish_time=t,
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
