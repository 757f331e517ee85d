"""The robot's measured state for the controller nodes: /joint_states and /odom, validated and aged.

Node edge code (rclpy). ``latest(now)`` returns (q (14,), base (x, y, theta)) or the reason it cannot:
missing, older than the timeout in sim time, or rejected (NaN, missing joints, bytes that do not parse). Both
topics are taken serialized and read by :mod:`bow_cloth_control.cdr` (240 messages a second).
"""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import TwistStamped

from bow_cloth_control import cdr, ros_io
from bow_cloth_control import interface as bow


class RobotStateInput:
    def __init__(self, node, timeout: float, on_reject):
        self.timeout = timeout
        self._on_reject = on_reject
        self.q = self.base = None
        self.head_pan = 0.0
        self.t_q = self.t_base = -math.inf
        node.create_subscription(ros_io.msg_class(bow.JOINT_STATES), bow.JOINT_STATES.relative, self._on_joints,
                                 ros_io.qos(bow.JOINT_STATES), raw=True)
        node.create_subscription(ros_io.msg_class(bow.ODOM), bow.ODOM.relative, self._on_odom, ros_io.qos(bow.ODOM),
                                 raw=True)

    def _on_joints(self, data: bytes) -> None:
        try:
            msg = cdr.joint_state(data)
            q, _ = ros_io.joint_positions_from_msg(msg, bow.ARM_JOINTS)
        except (cdr.CdrError, ros_io.RejectedInput) as err:
            return self._on_reject(f"joint_states rejected: {err}")
        self.q, self.t_q = q, msg.stamp
        try:  # the camera's pan, if the message has a finite one (else the last one stays)
            (pan,), _ = ros_io.joint_positions_from_msg(msg, (bow.HEAD_JOINT,))
            self.head_pan = float(pan)
        except ros_io.RejectedInput:
            pass

    def _on_odom(self, data: bytes) -> None:
        try:
            self.t_base, self.base = planar_odom(data)
        except ros_io.RejectedInput as err:
            return self._on_reject(str(err))

    def latest(self, now: float):
        """((q, base), "") when both are fresh, else (None, reason)."""
        if self.q is None or self.base is None:
            return None, "waiting for joint_states and odom"
        age = now - min(self.t_q, self.t_base)
        if age > self.timeout:
            return None, f"robot state is {age:.3f} s old (timeout {self.timeout} s)"
        return (np.array(self.q), self.base), ""


def planar_odom(data: bytes) -> tuple[float, tuple[float, float, float]]:
    """(stamp [s], (x [m], y [m], theta [rad])) of a serialized ``/odom``; RejectedInput if it does not parse, holds
    NaN or inf, or its orientation is not a unit rotation about z."""
    try:
        msg = cdr.odometry_pose(data)
    except cdr.CdrError as err:
        raise ros_io.RejectedInput(f"odom rejected: {err}") from None
    (x, y, _), (ox, oy, oz, ow) = msg.position, msg.orientation
    if not all(math.isfinite(v) for v in (x, y, ox, oy, oz, ow)):
        raise ros_io.RejectedInput("odom holds NaN or inf")
    if abs(ox) > 1e-6 or abs(oy) > 1e-6 or abs(oz * oz + ow * ow - 1.0) > 1e-3:
        raise ros_io.RejectedInput("odom orientation is not a unit rotation about z")
    return msg.stamp, (x, y, 2.0 * math.atan2(oz, ow))


def zero_twist_stamped(stamp, frame_id: str):
    msg = TwistStamped()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    return msg
