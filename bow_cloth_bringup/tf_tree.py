"""The robot's TF tree from its URDF and joint states (what ``robot_state_publisher`` would publish), and the
CDR bytes of a ``tf2_msgs/msg/TFMessage`` for a recording.

tf2_msgs is not among the PyPI wheels, so its one message is encoded here: a sequence of
``geometry_msgs/TransformStamped`` in little-endian CDR (XCDR1), which any ROS 2 reader decodes from the
``ros2msg`` schema :data:`TF_MESSAGE_DEFINITION` the recording carries.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from urdf_parser_py.urdf import URDF

from bow_cloth_control import interface as bow
from bow_cloth_control.cdr import CdrWriter
from bow_cloth_control.quaternions import R2q

TF_MESSAGE_TYPE = "tf2_msgs/msg/TFMessage"
TF_MESSAGE_TEXT = "geometry_msgs/TransformStamped[] transforms\n"


@dataclass(frozen=True)
class Transform:
    """``child`` in ``parent``: rotation R (3, 3) and translation p (3,) [m]."""

    parent: str
    child: str
    R: np.ndarray
    p: np.ndarray


def rpy_matrix(rpy) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw [rad] as a rotation matrix: Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about the unit ``axis`` (3,) (Rodrigues)."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


class RobotTf:
    """The URDF's joints as TF transforms: the fixed ones once (``/tf_static``), the moving ones from joint
    positions (``/tf``), and the base from its planar pose in ``odom``."""

    def __init__(self, urdf_text: str):
        robot = URDF.from_xml_string(urdf_text)
        self.fixed, self.moving = [], []
        for j in robot.joints:
            origin = j.origin
            R0 = rpy_matrix(origin.rpy if origin is not None and origin.rpy else (0.0, 0.0, 0.0))
            p0 = np.array(origin.xyz if origin is not None and origin.xyz else (0.0, 0.0, 0.0), dtype=float)
            if j.type == "fixed":
                self.fixed.append(Transform(j.parent, j.child, R0, p0))
            elif j.type in ("revolute", "continuous", "prismatic"):
                axis = np.array(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
                self.moving.append((j.name, j.type, j.parent, j.child, R0, p0, axis))
            else:
                raise ValueError(f"joint '{j.name}': type '{j.type}' has no TF here")

    def static(self) -> list[Transform]:
        return list(self.fixed)

    def joints(self, names, positions) -> list[Transform]:
        """The moving joints' transforms at ``positions`` (by ``names``; a joint not given is left out, as
        robot_state_publisher leaves it)."""
        q = dict(zip(names, positions))
        out = []
        for name, kind, parent, child, R0, p0, axis in self.moving:
            if name not in q:
                continue
            if kind == "prismatic":
                out.append(Transform(parent, child, R0, p0 + R0 @ (axis * q[name])))
            else:
                out.append(Transform(parent, child, R0 @ axis_angle_matrix(axis, q[name]), p0))
        return out


def base_transform(x: float, y: float, theta: float) -> Transform:
    """``base_link`` in ``odom`` for the planar pose (x, y [m], theta [rad])."""
    return Transform(bow.FRAME_ODOM, bow.FRAME_BASE, axis_angle_matrix((0.0, 0.0, 1.0), theta),
                     np.array([x, y, 0.0]))


def tf_message(transforms: list[Transform], stamp_ns: int) -> bytes:
    """The serialized ``tf2_msgs/msg/TFMessage`` of ``transforms``, each stamped ``stamp_ns`` [ns]."""
    w = CdrWriter()
    w.u32(len(transforms))
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    for t in transforms:
        w.stamp(sec, nsec)
        w.string(t.parent)
        w.string(t.child)
        w.f64s([float(x) for x in t.p])
        qw, qx, qy, qz = R2q(np.ascontiguousarray(t.R, dtype=float))
        w.f64s([float(qx), float(qy), float(qz), float(qw)])
    return bytes(w)
