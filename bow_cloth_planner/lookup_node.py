"""The pose-lookup node: psi_H -> psi_R^d through the table of eq. 4's optima.

Subscribes to ``/human/task_frame`` + ``/human/hands`` (paired by stamp); for each new pair publishes
``/robot/desired_task_frame`` + ``/robot/desired_hands`` with the *input's* stamp: the table's relative pose
for the person's hand separation and tilt, composed with their measured frame. Nothing is published
without new input (a stale target is never re-stamped as fresh); an input older than the last one, or with
NaN, is rejected; one outside the table is clamped to its edge and flagged in ``/diagnostics``. A frame or hands
message not in ``odom`` is rejected (counted as ``wrong_frame``) like a NaN one: nothing is published for
``reject_hold``, so downstream the desired frame goes stale and the robot holds. Each input that gives no desired
frame (rejected or held back) has its stamp on ``/robot/no_desired_hands``: a lock-stepped simulation waiting on
the frame's answer goes on at once.

    ros2 run bow_cloth_planner pose_lookup --ros-args --params-file config/pose_lookup.yaml
"""
from __future__ import annotations

import math
import sys

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseArray, PoseStamped
from rclpy.node import Node
from std_msgs.msg import Header

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.node_main import run
from bow_cloth_control.node_params import Param, ParameterError, declare_all, guard_updates, params_dataclass
from bow_cloth_control.resources import pose_table_path
from bow_cloth_control.task_frame import load_kernels
from bow_cloth_planner.table import PoseTable, desired_robot_frame

SCHEMA = (
    Param("table_path", "", "the pose table (JSON); empty: the shipped config/pose_lookup.json"),
    Param("reject_hold", 0.5, "after an invalid human frame no desired frame is published for this long, so the "
          "controllers hold (a source that sends NaN is not trusted at once again)", "s", 0.0, 60.0),
    Param("diagnostics_period", 1.0, "period of /diagnostics", "s", 0.05, 60.0),
)


LookupParams = params_dataclass("LookupParams", SCHEMA)


def frame_msgs(frame, stamp):
    """(PoseStamped, PoseArray) of a TaskFrame in odom with ``stamp`` (the shared encoding of psi)."""
    q = frame.quat_wxyz
    pose = PoseStamped(pose=ros_io.pose_msg(frame.p, (q[1], q[2], q[3], q[0])))
    pose.header.stamp, pose.header.frame_id = stamp, bow.FRAME_ODOM
    left, right = frame.hands()
    hands = PoseArray(poses=[ros_io.pose_msg(left), ros_io.pose_msg(right)])
    hands.header.stamp, hands.header.frame_id = stamp, bow.FRAME_ODOM
    return pose, hands


class PoseLookup(Node):
    def __init__(self, *, context=None, node_name: str = "pose_lookup", **kwargs):
        super().__init__(node_name, context=context, **kwargs)
        self.params = LookupParams(**declare_all(self, SCHEMA))
        load_kernels()  # now, not on the first message
        guard_updates(self, SCHEMA)
        path = self.params.table_path or str(pose_table_path())
        try:
            self.table = PoseTable.load(path)
        except (OSError, ValueError, KeyError) as err:
            raise ParameterError(f"parameter 'table_path' = {path!r}: cannot load the table ({err})") from None
        self._pair = ros_io.StampPair(self._on_human)
        self.t_last = -math.inf
        self.counts = {"published": 0, "clamped": 0, "rejected": 0, "wrong_frame": 0, "held": 0}
        self.t_rejected = -math.inf
        self.reason, self.last_clamped = "", False
        def sub(t, cb):
            return self.create_subscription(ros_io.msg_class(t), t.relative, cb, ros_io.qos(t))
        sub(bow.HUMAN_TASK_FRAME, lambda m: self._on_human_part(0, m, "human task frame"))
        sub(bow.HUMAN_HANDS, lambda m: self._on_human_part(1, m, "human hands"))
        def pub(t):
            return self.create_publisher(ros_io.msg_class(t), t.relative, ros_io.qos(t))
        self.pub_frame, self.pub_hands, self.pub_diag = pub(bow.DESIRED_TASK_FRAME), pub(bow.DESIRED_HANDS), \
            pub(bow.DIAGNOSTICS)
        self.pub_no_desired = pub(bow.NO_DESIRED_HANDS)
        self.create_timer(self.params.diagnostics_period, self._publish_diagnostics)
        g = self.table.metadata["grid"]
        self.get_logger().info(f"pose lookup: {path}, w_H {g['w_h'][0]}..{g['w_h'][-1]} m, "
                               f"tilt {g['alpha_deg'][0]}..{g['alpha_deg'][-1]} deg")

    def _reject(self, reason: str, stamp) -> None:
        self.counts["rejected"] += 1
        self.reason = reason
        self.get_logger().warning(reason, throttle_duration_sec=2.0)
        self._no_answer(stamp)

    def _no_answer(self, stamp) -> None:
        """The input stamped ``stamp`` gives no desired frame: said, so that nothing waits for one."""
        self.pub_no_desired.publish(Header(stamp=stamp, frame_id=bow.FRAME_ODOM))

    def _on_human_part(self, index: int, msg, what: str) -> None:
        """One half of the human (frame, hands) pair; checked for its frame before it is paired."""
        try:
            ros_io.require_frame(msg, bow.FRAME_ODOM, what)
        except ros_io.WrongFrame as err:
            self.counts["wrong_frame"] += 1
            self.t_rejected = self.get_clock().now().nanoseconds * 1e-9  # not trusted for reject_hold
            return self._reject(f"{what} rejected: {err}", msg.header.stamp)
        self._pair.put(index, msg)

    def _on_human(self, f, h) -> None:
        t = ros_io.time_from_msg(f.header.stamp)
        if t <= self.t_last:
            return self._reject(f"human frame stamped {t:.3f} s is not newer than the last ({self.t_last:.3f} s)",
                                f.header.stamp)
        try:
            human = ros_io.desired_frame_from_msgs(f, h)
            desired, clamped = desired_robot_frame(human, self.table)
        except (ros_io.RejectedInput, ValueError) as err:
            self.t_rejected = self.get_clock().now().nanoseconds * 1e-9
            return self._reject(f"human task frame rejected: {err}", f.header.stamp)
        self.t_last = t
        if self.get_clock().now().nanoseconds * 1e-9 < self.t_rejected + self.params.reject_hold:
            self.counts["held"] += 1
            return self._no_answer(f.header.stamp)
        if clamped:
            self.counts["clamped"] += 1
        self.last_clamped = clamped
        pose, hands = frame_msgs(desired, f.header.stamp)
        self.pub_frame.publish(pose)
        self.pub_hands.publish(hands)
        self.counts["published"] += 1

    def _publish_diagnostics(self) -> None:
        level = DiagnosticStatus.WARN if self.last_clamped else DiagnosticStatus.OK
        message = ("human configuration outside the table: clamped to its edge" if self.last_clamped
                          else "ok" if self.counts["published"] else "waiting for the human task frame")
        self.pub_diag.publish(ros_io.status_msg(f"{self.get_name()}: pose lookup", "planner", level, message,
                                                dict(self.counts, last_reason=self.reason),
                                                self.get_clock().now().to_msg()))


def main(args=None) -> int:
    """``ros2 run bow_cloth_planner pose_lookup`` / ``bow-pose-lookup``."""
    return run(PoseLookup, "pose_lookup", args)


if __name__ == "__main__":
    sys.exit(main())
