"""The robot's measured state for the controller nodes: /joint_states and /odom, validated and aged.

Node edge code (rclpy). ``latest(now)`` returns (q (14,), base (x, y, theta)) or the reason it cannot:
missing, older than the timeout in sim time, or rejected (NaN, missing joints).
"""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import TwistStamped

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io


class RobotStateInput:
    def __init__(self, node, timeout: float, on_reject):
        self.timeout = timeout
        self._on_reject = on_reject
        self.q = self.base = None
        self.head_pan = 0.0
        self.t_q = self.t_base = -math.inf
        node.create_subscription(ros_io.msg_class(bow.JOINT_STATES), bow.JOINT_STATES.relative, self._on_joints,
                                 ros_io.qos(bow.JOINT_STATES))
        node.create_subscription(ros_io.msg_class(bow.ODOM), bow.ODOM.relative, self._on_odom, ros_io.qos(bow.ODOM))

    def _on_joints(self, msg) -> None:
        try:
            q, _ = ros_io.joint_positions_from_msg(msg, bow.ARM_JOINTS)
        except ros_io.RejectedInput as err:
            return self._on_reject(f"joint_states rejected: {err}")
        self.q, self.t_q = q, ros_io.time_from_msg(msg.header.stamp)
        try:  # the camera's pan, if the message has a finite one (else the last one stays)
            (pan,), _ = ros_io.joint_positions_from_msg(msg, (bow.HEAD_JOINT,))
            self.head_pan = float(pan)
        except ros_io.RejectedInput:
            pass

    def _on_odom(self, msg) -> None:
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        values = (p.x, p.y, o.x, o.y, o.z, o.w)
        if not all(math.isfinite(v) for v in values):
            return self._on_reject("odom holds NaN or inf")
        if abs(o.x) > 1e-6 or abs(o.y) > 1e-6 or abs(o.z * o.z + o.w * o.w - 1.0) > 1e-3:
            return self._on_reject("odom orientation is not a unit rotation about z")
        self.base, self.t_base = (p.x, p.y, 2.0 * math.atan2(o.z, o.w)), ros_io.time_from_msg(msg.header.stamp)

    def latest(self, now: float):
        """((q, base), "") when both are fresh, else (None, reason)."""
        if self.q is None or self.base is None:
            return None, "waiting for joint_states and odom"
        age = now - min(self.t_q, self.t_base)
        if age > self.timeout:
            return None, f"robot state is {age:.3f} s old (timeout {self.timeout} s)"
        return (np.array(self.q), self.base), ""


def zero_twist_stamped(stamp, frame_id: str):
    msg = TwistStamped()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    return msg
