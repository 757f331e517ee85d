"""Perception replaced by ground truth: the simulated person's true hands as ``/human/hands`` + ``/human/task_frame``.

Subscribes to ``/ground_truth/person/hands`` (the fake BOW's, at its strain rate) and republishes every
``rate``-th sample as the hand-extraction node would (odom frame, the ground truth's stamp), so a run with
it tells control errors apart from perception errors. Simulation only: a real robot has no ground truth.

    ros2 run bow_sim_bridge ground_truth_hands --ros-args -p use_sim_time:=true
"""
from __future__ import annotations

import math
import sys

from geometry_msgs.msg import PoseArray, PoseStamped
from rclpy.node import Node

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.node_main import run
from bow_cloth_control.node_params import Param, declare_all, guard_updates, params_dataclass
from bow_cloth_control.task_frame import TaskFrameError, load_kernels, task_frame

SCHEMA = (
    Param("rate", 15.0, "output rate, as the camera's (the ground truth comes faster)", "Hz", 0.1, 1000.0),
)
GroundTruthParams = params_dataclass("GroundTruthParams", SCHEMA)


class GroundTruthHands(Node):
    def __init__(self, *, context=None, node_name: str = "ground_truth_hands", **kwargs):
        super().__init__(node_name, context=context, **kwargs)
        self.params = GroundTruthParams(**declare_all(self, SCHEMA))
        load_kernels()  # now, not on the first message
        guard_updates(self, SCHEMA)
        self.t_next = -math.inf
        self.counts = {"published": 0, "rejected": 0}
        def pub(t):
            return self.create_publisher(ros_io.msg_class(t), t.relative, ros_io.qos(t))
        self.pub_hands, self.pub_frame = pub(bow.HUMAN_HANDS), pub(bow.HUMAN_TASK_FRAME)
        self.create_subscription(PoseArray, bow.GT_HANDS.relative, self._on_hands, ros_io.qos(bow.GT_HANDS))

    def _on_hands(self, msg: PoseArray) -> None:
        t = ros_io.time_from_msg(msg.header.stamp)
        if t < self.t_next - 1e-9 and t > self.t_next - 2.0 / self.params.rate:
            return
        try:
            if len(msg.poses) != 2:
                raise ros_io.RejectedInput(f"{len(msg.poses)} poses, expected 2")
            left, right = (ros_io.position_from_msg(p) for p in msg.poses)
            frame = task_frame(left, right)
        except (ros_io.RejectedInput, TaskFrameError) as err:
            self.counts["rejected"] += 1
            self.get_logger().warning(f"ground-truth hands rejected: {err}", throttle_duration_sec=2.0)
            return
        self.t_next = t + 1.0 / self.params.rate
        hands = PoseArray(poses=[ros_io.pose_msg(left), ros_io.pose_msg(right)])
        hands.header.stamp, hands.header.frame_id = msg.header.stamp, bow.FRAME_ODOM
        q = frame.quat_wxyz
        pose = PoseStamped(pose=ros_io.pose_msg(frame.p, (q[1], q[2], q[3], q[0])))
        pose.header.stamp, pose.header.frame_id = msg.header.stamp, bow.FRAME_ODOM
        self.pub_hands.publish(hands)
        self.pub_frame.publish(pose)
        self.counts["published"] += 1


def main(args=None) -> int:
    """``ros2 run bow_sim_bridge ground_truth_hands`` / ``bow-ground-truth-hands``."""
    return run(GroundTruthHands, "ground_truth_hands", args)


if __name__ == "__main__":
    sys.exit(main())
