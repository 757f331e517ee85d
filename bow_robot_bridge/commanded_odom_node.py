"""``/odom`` for a base that publishes none: the wheelchair's commanded (v, omega), integrated.

The lab's wheelchair takes ROS 1 ``/cmd_vel`` (geometry_msgs/Twist) and reports nothing back, so this node
assumes it does what it is told: it integrates the newest valid command (zero once it is older than
``command_timeout``) exactly along the unicycle's arc, at ``rate``, and publishes ``odom`` -> ``base_link`` with
wall-clock stamps. The drift is that of dead reckoning from commands: every wheel slip, the chair's own
acceleration limits and its response lag go uncorrected, and the error grows without bound with the distance
driven (measure it on the floor before trusting a run's base figures). Any node with wheel odometry can replace
this one: it only has to publish ``/odom`` as ``docs/interfaces.md`` says.

    ros2 run bow_robot_bridge commanded_odom --ros-args --params-file config/commanded_odom.yaml
"""
from __future__ import annotations

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.node_main import run
from bow_cloth_control.node_params import Param, declare_all, guard_updates, params_dataclass
from bow_robot_bridge.wall_clock import require_wall_clock, wall_clock_kwargs

SCHEMA = [
    Param("rate", 100.0, "rate of /odom", "Hz", 1.0, 1000.0),
    Param("cmd_vel_stamped", False, "take /cmd_vel as TwistStamped; false: Twist, as the wheelchair takes it"),
    Param("command_timeout", 0.5, "a command older than this counts as zero (the chair is assumed stopped)", "s",
          0.01, 10.0),
    Param("base_max_linear_velocity", 1.0, "the chair's own |v| limit: a faster command is integrated at it", "m/s",
          0.0, 5.0),
    Param("base_max_angular_velocity", 1.0, "the chair's own |omega| limit: a faster command is integrated at it",
          "rad/s", 0.0, 10.0),
    Param("initial_pose", [0.0, 0.0, 0.0], "x, y, theta of base_link in odom at start", "m, m, rad", length=3),
    Param("diagnostics_period", 1.0, "period of /diagnostics", "s", 0.05, 60.0),
]
CommandedOdomParams = params_dataclass("CommandedOdomParams", SCHEMA)


def unicycle_step(pose: tuple[float, float, float], v: float, omega: float, dt: float) -> tuple[float, float, float]:
    """The pose (x, y, theta) after ``dt`` [s] at constant (v [m/s], omega [rad/s]): exactly, along the arc."""
    x, y, th = pose
    dth = omega * dt
    if abs(dth) < 1e-9:  # straight (the arc's formula divides by omega)
        return x + v * dt * math.cos(th), y + v * dt * math.sin(th), th
    r = v / omega
    return x + r * (math.sin(th + dth) - math.sin(th)), y - r * (math.cos(th + dth) - math.cos(th)), th + dth


class CommandedOdom(Node):
    def __init__(self, *, context=None, node_name: str = "commanded_odom", **kwargs):
        super().__init__(node_name, context=context, **wall_clock_kwargs(kwargs))
        p = self.params = CommandedOdomParams(**declare_all(self, SCHEMA))
        guard_updates(self, SCHEMA)
        require_wall_clock(self)
        self.pose = tuple(p.initial_pose)
        self._command = (0.0, 0.0)
        self._received = -math.inf  # [s, monotonic]
        self._last = time.monotonic()
        self.counts = {"accepted": 0, "rejected": 0, "clamped": 0, "timeouts": 0}
        self._was_fresh = False
        self.last_rejection = ""
        self.pub_odom = self.create_publisher(Odometry, bow.ODOM.relative, ros_io.qos(bow.ODOM))
        self.pub_diag = self.create_publisher(ros_io.msg_class(bow.DIAGNOSTICS), bow.DIAGNOSTICS.relative,
                                              ros_io.qos(bow.DIAGNOSTICS))
        self.create_subscription(TwistStamped if p.cmd_vel_stamped else Twist, bow.CMD_VEL.relative,
                                 self._on_cmd_vel, ros_io.driver_qos(bow.CMD_VEL))
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # dead reckoning must not jump with the wall clock
        self.create_timer(1.0 / p.rate, self._tick, clock=steady)
        self.create_timer(p.diagnostics_period, self._publish_diagnostics)

    def _on_cmd_vel(self, msg) -> None:
        twist = msg.twist if isinstance(msg, TwistStamped) else msg
        p = self.params
        try:
            v, omega = ros_io.base_velocity_from_twist(twist)
        except ros_io.RejectedInput as err:
            self.counts["rejected"] += 1
            self.last_rejection = str(err)
            self._received = -math.inf
            # what the chair does with it is its driver's affair (unknown here): the estimate assumes it stops
            self.get_logger().warning(f"rejected base command: {err}; integrating zero", throttle_duration_sec=1.0)
            return
        # the relay hands the chair whatever it is sent, and the chair drives at most at its own limits
        vc = max(-p.base_max_linear_velocity, min(p.base_max_linear_velocity, v))
        wc = max(-p.base_max_angular_velocity, min(p.base_max_angular_velocity, omega))
        if (vc, wc) != (v, omega):
            self.counts["clamped"] += 1
            self.get_logger().warning(f"base command ({v:.3f}, {omega:.3f}) beyond the chair's limits: integrated "
                                      f"at ({vc:.3f}, {wc:.3f})", throttle_duration_sec=1.0)
        self._command, self._received = (vc, wc), time.monotonic()
        self.counts["accepted"] += 1

    def _tick(self) -> None:
        now = time.monotonic()
        fresh = now - self._received <= self.params.command_timeout
        if self._was_fresh and not fresh:
            self.counts["timeouts"] += 1
        self._was_fresh = fresh
        v, omega = self._command if fresh else (0.0, 0.0)
        self.pose = unicycle_step(self.pose, v, omega, now - self._last)
        self._last = now
        x, y, th = self.pose
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id, msg.child_frame_id = bow.FRAME_ODOM, bow.FRAME_BASE
        msg.pose.pose = ros_io.pose_msg((x, y, 0.0), ros_io.yaw_quat_xyzw(th))
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, omega
        self.pub_odom.publish(msg)

    def _publish_diagnostics(self) -> None:
        values = dict(self.counts, last_rejection=self.last_rejection, source="commanded (dead reckoning)",
                      x=f"{self.pose[0]:.3f}", y=f"{self.pose[1]:.3f}", theta=f"{self.pose[2]:.4f}")
        self.pub_diag.publish(ros_io.status_msg(f"{self.get_name()}: commanded odometry", "wheelchair",
                                                DiagnosticStatus.OK, "integrating /cmd_vel", values,
                                                self.get_clock().now().to_msg()))


def main(args=None) -> int:
    """``ros2 run bow_robot_bridge commanded_odom`` / ``bow-commanded-odom``."""
    return run(CommandedOdom, "commanded_odom", args)


if __name__ == "__main__":
    sys.exit(main())
