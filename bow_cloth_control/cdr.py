"""The robot's state messages read straight from their serialized bytes (CDR, as ``raw=True`` hands them over).

Turning an ``/odom`` message into rclpy's Python objects costs ~85 µs here (19 nested messages), a
``/joint_states`` one ~26 µs; the controllers take 240 of them a second and use a few numbers of each. These
readers (~18 µs each, a joint state's names matched as bytes when they repeat) take those numbers from the
bytes: XCDR1 (ROS 2's encoding), little or big endian, primitives aligned to their size from the start of the
payload. Anything that does not parse raises :class:`CdrError`.

:class:`CdrWriter` goes the other way for the messages whose Python objects cost the most to build (a sheet's
marker of 1350 points: ~15 ms through rclpy's objects and serialization) or that no wheel provides (tf2's
TFMessage): publishers and recorders take its bytes as they are.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np


class CdrError(ValueError):
    """The bytes are not the expected message."""


@dataclass(frozen=True)
class JointStateView:
    """What the controllers use of a ``sensor_msgs/JointState``: stamp [s], names, positions and velocities
    ((n,), [rad], [rad/s]; a sequence may be empty or of another length than ``name``, as the message allows)."""

    stamp: float
    name: tuple
    position: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class OdometryPose:
    """What the controllers use of a ``nav_msgs/Odometry``: stamp [s], position (x, y, z) [m] and orientation
    (x, y, z, w)."""

    stamp: float
    position: tuple
    orientation: tuple


class _Reader:
    def __init__(self, data: bytes):
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CdrError("no CDR encapsulation header")
        self.data, self.pos = memoryview(data), 4
        self.end = "<" if data[1] == 1 else ">"

    def _align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def _take(self, fmt: str, size: int, align: int):
        self._align(align)
        if self.pos + size > len(self.data):
            raise CdrError("message ends early")
        value = struct.unpack_from(self.end + fmt, self.data, self.pos)
        self.pos += size
        return value

    def u32(self) -> int:
        return self._take("I", 4, 4)[0]

    def stamp(self) -> float:
        sec, nanosec = self._take("iI", 8, 4)
        return sec + nanosec * 1e-9

    def string(self) -> bytes:
        n = self.u32()
        if n == 0 or self.pos + n > len(self.data) or self.data[self.pos + n - 1] != 0:
            raise CdrError("bad string")
        s = bytes(self.data[self.pos:self.pos + n - 1])
        self.pos += n
        return s

    def doubles(self, n: int) -> np.ndarray:
        if n:
            self._align(8)
        if self.pos + 8 * n > len(self.data):
            raise CdrError("message ends early")
        out = np.frombuffer(self.data, dtype=self.end + "f8", count=n, offset=self.pos).astype(float)
        self.pos += 8 * n
        return out

    def double_sequence(self) -> np.ndarray:
        n = self.u32()
        if n > len(self.data) // 8:
            raise CdrError("sequence longer than the message")
        return self.doubles(n)


# (offset, bytes, names) of the last name sequence read: a robot's joint states repeat the same names, which
# are then matched as bytes rather than read string by string
_last_names: tuple = (-1, b"", ())


def _names(r: _Reader, data: bytes) -> tuple:
    global _last_names
    start, block, names = _last_names
    if r.pos == start and data[start:start + len(block)] == block:
        r.pos += len(block)
        return names
    start = r.pos
    n = r.u32()
    if n > len(data) // 5:
        raise CdrError("more names than the message holds")
    names = tuple(r.string().decode() for _ in range(n))
    _last_names = (start, bytes(data[start:r.pos]), names)
    return names


def joint_state(data: bytes) -> JointStateView:
    """The :class:`JointStateView` of a serialized ``sensor_msgs/msg/JointState``."""
    r = _Reader(data)
    try:
        stamp = r.stamp()
        r.string()  # frame_id
        names = _names(r, data)
        position = r.double_sequence()
        velocity = r.double_sequence()
    except (struct.error, UnicodeDecodeError) as err:
        raise CdrError(str(err)) from None
    return JointStateView(stamp, names, position, velocity)


def odometry_pose(data: bytes) -> OdometryPose:
    """The :class:`OdometryPose` of a serialized ``nav_msgs/msg/Odometry``."""
    r = _Reader(data)
    try:
        stamp = r.stamp()
        r.string()  # header.frame_id
        r.string()  # child_frame_id
        pose = r.doubles(7)
    except struct.error as err:
        raise CdrError(str(err)) from None
    return OdometryPose(stamp, tuple(float(v) for v in pose[:3]), tuple(float(v) for v in pose[3:]))


class CdrWriter:
    """Little-endian CDR (XCDR1): primitives aligned to their size from the payload's start, strings with their
    terminating NUL, sequences as a uint32 count then the elements. ``bytes(writer)`` is the serialized message."""

    def __init__(self):
        self.buf = bytearray(b"\x00\x01\x00\x00")  # encapsulation: CDR_LE

    def __bytes__(self) -> bytes:
        return bytes(self.buf)

    def _align(self, n: int) -> None:
        self.buf += b"\x00" * ((-(len(self.buf) - 4)) % n)

    def u8(self, v: int) -> None:  # also a bool
        self.buf.append(int(v))

    def u32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<I", v)

    def i32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<i", v)

    def stamp(self, sec: int, nanosec: int) -> None:
        self.i32(sec)
        self.u32(nanosec)

    def string(self, s: str) -> None:
        data = s.encode() + b"\x00"
        self.u32(len(data))
        self.buf += data

    def f64s(self, values) -> None:
        """Doubles (any shape, written in C order): one field after another, or a sequence's rows."""
        a = np.ascontiguousarray(values, dtype="<f8")
        if a.size:
            self._align(8)
            self.buf += a.tobytes()

    def f32s(self, values) -> None:
        a = np.ascontiguousarray(values, dtype="<f4")
        if a.size:
            self._align(4)
            self.buf += a.tobytes()
