"""The whole-body QP node (eqs. 8-11): desired gripper twists -> arm joint velocities and /cmd_vel.

Subscribes to ``/task_controller/{left,right}_gripper_twist`` (paired by stamp), ``/joint_states``,
``/odom`` and ``/human/hands`` (the arms keep clear of the camera's sight lines to them,
``sight_clearance``) and, while it is fresh, ``/task_controller/base_plan`` (the base follows it,
``weight_base_plan``); on each pair of twists (or, when they stop, at ``control_rate``) solves the QP and publishes
``/arm_velocity_controller/commands`` (14 values, ARM_JOINTS order), ``/cmd_vel`` (TwistStamped, or Twist
with ``cmd_vel_stamped:=false``), within the URDF's velocity limits, and, while it tracks, the head pan
towards the hands on ``/head_position_controller/commands`` (``head_tracking``). Stale or rejected input,
or a QP that cannot be solved even relaxed, gives a zero command in the same period, said in ``/diagnostics``
and counted. All-zero gripper twists (the task controller holding) give an exactly zero command, without the
null-space posture motion.

    ros2 run bow_cloth_control wholebody_qp --ros-args --params-file config/wholebody_qp.yaml
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from bow_cloth_control import compiled, gc_pauses, ros_io
from bow_cloth_control import interface as bow
from bow_cloth_control.control_clock import ClockWatch, loop_deadlines
from bow_cloth_control.controller import WholeBodyController
from bow_cloth_control.node_main import run
from bow_cloth_control.node_params import Param, declare_all, guard_updates, params_dataclass
from bow_cloth_control.robot_model import URDF_PARAM, RobotModel
from bow_cloth_control.robot_state import RobotStateInput
from bow_cloth_control.task_controller import TaskCommand
from bow_cloth_control.wholebody_qp import QpError, QpLimits, QpWeights

SCHEMA = (
    Param("control_rate", 100.0, "rate of the control loop: of the task controller's twists, and of the timer "
          "that commands when they stop coming", "Hz", 1.0, 1000.0),
    Param("compute_on_twists", True, "solve when the task controller's twists arrive (the chain from the state to "
          "the command takes one tick); the timer then solves only when the latest twists are two periods old. "
          "false: solve on the timer alone"),
    Param("input_timeout", 0.1, "inputs older than this (sim time) make the command zero", "s", 0.001, 10.0),
    URDF_PARAM,
    Param("cmd_vel_stamped", True, "publish /cmd_vel as TwistStamped (diff_drive_controller); false: Twist"),
    Param("weight_internal", 1.0, "lambda_1: internal (null-space) motion, steered to the posture", "", 0.0, 1e3),
    Param("weight_base", 0.1, "lambda_2: base motion", "", 0.0, 1e3),
    Param("weight_arm_effort", 0.04, "lambda_3: arm joint speeds (makes the base lead straight ahead)", "", 0.0, 1e3),
    Param("weight_base_plan", 0.1, "weight of the base's distance from the predictive layer's plan "
          "(/task_controller/base_plan, while fresh); 0: the plan is ignored", "", 0.0, 1e3),
    Param("posture_gain", 1.0, "k_p of the null-space posture velocity towards the start pose", "1/s", 0.0, 100.0),
    Param("weight_gripper_orientation", 0.03, "> 0: eq. 7 (the grippers' orientation in the task frame) as a cost of "
          "this weight instead of an equality, so the grippers may turn from their grasp; 0: the equality", "",
          0.0, 1e3),
    Param("base_max_linear_velocity", 1.0, "|v| limit", "m/s", 0.0, 5.0),
    Param("base_max_angular_velocity", 1.0, "|omega| limit", "rad/s", 0.0, 10.0),
    Param("joint_margin", 0.05, "kept from every joint limit", "rad", 0.0, 0.5),
    Param("barrier_gain", 5.0, "gamma of the joint-limit barriers", "1/s", 0.01, 100.0),
    Param("torso_clearance", 0.30, "grippers stay ahead of this x in the torso frame", "m", 0.0, 1.0),
    Param("gripper_clearance", 0.10, "grippers stay this far apart", "m", 0.0, 1.0),
    Param("sight_clearance", 0.10, "arms stay this far from the camera's sight lines to the hands; 0: off", "m",
          0.0, 0.5),
    Param("head_tracking", True, "turn the head (camera) towards the person's hands"),
    Param("person_keep_out", 1.1, "a barrier keeps base_link this far from the person's hands' midpoint (beyond "
          "the paper; 0: off)", "m", 0.0, 5.0),
    Param("person_clearance", 0.4, "a barrier keeps the arms' skeletons this far from the person's body axis, "
          "taken person_behind_hands behind their hands (beyond the paper; 0: off)", "m", 0.0, 2.0),
    Param("person_behind_hands", 0.35, "the person's body axis this far behind their hands' midpoint, as they "
          "face", "m", 0.0, 1.0),
    Param("sight_timeout", 2.0, "hands older than this are not kept in view", "s", 0.01, 60.0),
    Param("sight_max_distance", 3.0, "hands farther than this from the robot are not believed (rejected)", "m",
          0.1, 100.0),
    Param("diagnostics_period", 1.0, "period of /diagnostics", "s", 0.05, 60.0),
)


WholeBodyParams = params_dataclass("WholeBodyParams", SCHEMA)


def twist_arrays(msg) -> tuple[np.ndarray, np.ndarray]:
    v = np.array([msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z])
    w = np.array([msg.twist.angular.x, msg.twist.angular.y, msg.twist.angular.z])
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(w))):
        raise ros_io.RejectedInput("gripper twist holds NaN or inf")
    return v, w


def build_controller(p, urdf_file: str | None = None) -> WholeBodyController:
    """The whole-body controller the QP's parameters ``p`` describe (its parameters object, or any with their
    names), on the robot model in ``urdf_file`` (None: the shipped one)."""
    weights = QpWeights(p.weight_internal, p.weight_base, p.weight_arm_effort, p.posture_gain,
                        gripper_orientation=p.weight_gripper_orientation)
    controller = WholeBodyController(weights=weights, urdf_file=urdf_file)
    kin = controller.kin
    controller.limits = QpLimits(kin.lower, kin.upper, kin.velocity, p.base_max_linear_velocity,
                                 p.base_max_angular_velocity, p.joint_margin, p.barrier_gain,
                                 p.torso_clearance, gripper_clearance=p.gripper_clearance,
                                 sight_clearance=p.sight_clearance, person_keep_out=p.person_keep_out,
                                 person_clearance=p.person_clearance, person_behind_hands=p.person_behind_hands)
    return controller


class WholeBodyQpNode(Node):
    def __init__(self, *, context=None, node_name: str = "wholebody_qp", **kwargs):
        super().__init__(node_name, context=context, **kwargs)
        self.params = WholeBodyParams(**declare_all(self, SCHEMA))
        p = self.params
        guard_updates(self, SCHEMA)
        self.model = RobotModel(self, p.urdf_path, self._build_controller)
        self._build_controller(self.model.file)
        self.state = RobotStateInput(self, p.input_timeout, self._reject)
        self._pair = ros_io.StampPair(self._on_twists)
        self.command, self.t_command = None, -math.inf
        self.counts = {"ticks": 0, "zero_commands": 0, "rejected": 0, "wrong_frame": 0, "qp_failures": 0,
                       "qp_relaxed": 0, "planned_ticks": 0}
        self.mode, self.reason, self.qp_status = "waiting", "", "none"
        self.last_rejection = ""  # kept apart from `reason`, which the next zero output overwrites
        self.solve_us = self.tick_us = 0.0
        self.margin = math.nan
        def sub(t, cb):
            return self.create_subscription(ros_io.msg_class(t), t.relative, cb, ros_io.qos(t))
        sub(bow.LEFT_GRIPPER_TWIST, lambda m: self._pair.put(0, m))
        sub(bow.RIGHT_GRIPPER_TWIST, lambda m: self._pair.put(1, m))
        self.base_plan, self.t_base_plan = None, -math.inf
        if p.weight_base_plan > 0.0:
            sub(bow.BASE_PLAN, self._on_base_plan)
        self.hands, self.t_hands = None, -math.inf
        if max(p.sight_clearance, p.person_keep_out, p.person_clearance) > 0.0 or p.head_tracking:
            sub(bow.HUMAN_HANDS, self._on_hands)
        self.pub_head = self.create_publisher(Float64MultiArray, bow.HEAD_PAN_COMMAND.relative,
                                              ros_io.qos(bow.HEAD_PAN_COMMAND)) if p.head_tracking else None
        self.pub_arm = self.create_publisher(Float64MultiArray, bow.ARM_VELOCITY_COMMAND.relative,
                                             ros_io.qos(bow.ARM_VELOCITY_COMMAND))
        self.pub_base = self.create_publisher(TwistStamped if p.cmd_vel_stamped else Twist, bow.CMD_VEL.relative,
                                              ros_io.qos(bow.CMD_VEL))
        self.pub_diag = self.create_publisher(ros_io.msg_class(bow.DIAGNOSTICS), bow.DIAGNOSTICS.relative,
                                              ros_io.qos(bow.DIAGNOSTICS))
        self.deadlines = loop_deadlines(self, 1.0 / p.control_rate)
        self.create_timer(1.0 / p.control_rate, self._on_timer)
        self.clock_watch = ClockWatch(self)
        self.create_timer(p.diagnostics_period, self._publish_diagnostics)
        note = compiled.compile_note(self.controller.kin.kernel_load_s)
        if note:
            self.get_logger().info(note)
        self.get_logger().info(f"whole-body QP at {p.control_rate:g} Hz (proxsuite, eps_abs 1e-9)")

    def _build_controller(self, urdf_file: str) -> None:
        """The controller on the robot model in ``urdf_file`` (its limits, kinematics and head camera); it
        captures its posture target again at its next tick."""
        self.controller = build_controller(self.params, urdf_file)

    def _reject(self, reason: str, wrong_frame: bool = False) -> None:
        self.counts["rejected"] += 1
        self.counts["wrong_frame"] += wrong_frame
        self.reason = self.last_rejection = reason
        self.get_logger().warning(reason, throttle_duration_sec=2.0)

    def _on_twists(self, l, r) -> None:
        try:
            for msg, side in ((l, "left"), (r, "right")):
                ros_io.require_frame(msg, bow.FRAME_ODOM, f"{side} gripper twist")
            (v_l, w_l), (v_r, w_r) = twist_arrays(l), twist_arrays(r)
        except ros_io.RejectedInput as err:
            self.command = None  # never act on older twists once a bad pair came: zero in this same period
            self._reject(str(err), wrong_frame=isinstance(err, ros_io.WrongFrame))
        else:
            self.command = TaskCommand(v_l, v_r, w_l, w_r, np.zeros(7), math.nan, math.nan, math.nan)
            self.t_command = ros_io.time_from_msg(l.header.stamp)
        if self.params.compute_on_twists:
            self._tick(on_twists=True)

    def _on_timer(self) -> None:
        """Solve on the timer when no twists are coming: their tick's stamp two periods old (a sim clock ticks
        up to 1.7 periods apart at 120 Hz, so a live task controller's next pair is not pre-empted)."""
        now = self.get_clock().now().nanoseconds * 1e-9
        if not self.params.compute_on_twists or now - self.t_command >= 2.0 / self.params.control_rate:
            self._tick()

    def _on_base_plan(self, msg) -> None:
        try:
            ros_io.require_frame(msg, bow.FRAME_BASE, "base plan")
            u = np.array([msg.twist.linear.x, msg.twist.angular.z])
            if not np.all(np.isfinite(u)):
                raise ros_io.RejectedInput("base plan holds NaN or inf")
        except ros_io.RejectedInput as err:
            self.base_plan = None  # never follow an older plan once a bad one came
            return self._reject(f"base plan rejected: {err}", wrong_frame=isinstance(err, ros_io.WrongFrame))
        self.base_plan, self.t_base_plan = u, ros_io.time_from_msg(msg.header.stamp)

    def _fresh_plan(self, now: float):
        fresh = self.base_plan is not None and now - self.t_base_plan <= self.params.input_timeout
        return self.base_plan if fresh else None

    def _on_hands(self, msg) -> None:
        if len(msg.poses) != 2:
            return self._reject(f"human hands: expected 2 poses, got {len(msg.poses)}")
        try:
            ros_io.require_frame(msg, bow.FRAME_ODOM, "human hands")
            hands = np.array([ros_io.position_from_msg(pose) for pose in msg.poses])
        except ros_io.RejectedInput as err:
            return self._reject(f"human hands rejected: {err}", wrong_frame=isinstance(err, ros_io.WrongFrame))
        base = self.state.base
        if base is not None and np.max(np.hypot(hands[:, 0] - base[0], hands[:, 1] - base[1])) > \
                self.params.sight_max_distance:
            self.hands = None  # the person is not there: neither the head nor the arms follow such hands
            return self._reject(f"human hands more than {self.params.sight_max_distance:g} m from the robot")
        self.hands, self.t_hands = hands, ros_io.time_from_msg(msg.header.stamp)

    def _fresh_hands(self, now: float):
        return None if self.hands is None or now - self.t_hands > self.params.sight_timeout else self.hands

    def _sight(self, now: float, q: np.ndarray, base):
        p = self.params
        hands = self._fresh_hands(now) if max(p.sight_clearance, p.person_keep_out, p.person_clearance) > 0.0 else None
        return None if hands is None else self.controller.sight(q, base, hands, self.state.head_pan)

    def _track_head(self, now: float, base) -> None:
        """The camera turns towards the person while their hands are known and the robot tracks."""
        hands = self._fresh_hands(now)
        if self.pub_head is not None and hands is not None:
            pan = self.controller.head_pan_towards(base, hands.mean(axis=0))
            self.pub_head.publish(Float64MultiArray(data=[pan]))

    def _tick(self, on_twists: bool = False) -> None:
        t0 = time.perf_counter()
        now = self.get_clock().now().nanoseconds * 1e-9
        if on_twists or not self.params.compute_on_twists:  # the 100 Hz chain; the timer's solves are fallbacks
            self.deadlines.tick(now)
        self.counts["ticks"] += 1
        state, why = self.state.latest(now)
        if state is None:
            return self._zero(now, why)
        q, base = state
        c = self.controller
        if c.q_nominal is None:
            c.capture(q, base)
        self.margin = float(np.min(np.minimum(q - c.kin.lower, c.kin.upper - q)))
        if self.command is None or now - self.t_command > self.params.input_timeout:
            return self._zero(now, "no gripper twists" if self.command is None else
                              f"gripper twists are {now - self.t_command:.3f} s old")
        cmd = self.command
        if not (np.any(cmd.v_left) or np.any(cmd.v_right) or np.any(cmd.omega_left) or np.any(cmd.omega_right)):
            return self._zero(now, "the task controller holds (zero twists)")  # exactly zero, no null-space drift
        self._track_head(now, base)  # only while tracking: when the inputs are not trusted, the head holds too
        grippers = c.kin.grippers(q, base)
        try:
            plan = self._fresh_plan(now)
            self.counts["planned_ticks"] += plan is not None
            result = c.tick_qp(q, base, grippers, self.command, self._sight(now, q, base), plan,
                               self.params.weight_base_plan)
        except QpError as err:
            self.counts["qp_failures"] += 1
            self.qp_status = str(err)
            return self._zero(now, f"QP failed: {err}")
        self.qp_status = result.status
        if result.status == "relaxed":
            self.counts["qp_relaxed"] += 1
        u = np.clip(result.u, np.concatenate([-c.kin.velocity, [-c.limits.base_linear, -c.limits.base_angular]]),
                    np.concatenate([c.kin.velocity, [c.limits.base_linear, c.limits.base_angular]]))
        self._publish(now, u)
        self.mode, self.reason = "tracking" if result.status == "solved" else "tracking (orientation relaxed)", ""
        self.solve_us = result.solve_time_us
        self.tick_us = (time.perf_counter() - t0) * 1e6

    def _publish(self, now: float, u: np.ndarray) -> None:
        # the base first: a lock-stepped simulation goes on once the arm command is in (the base's it waits for
        # only briefly)
        if self.params.cmd_vel_stamped:
            msg = TwistStamped()
            msg.header.stamp, msg.header.frame_id = ros_io.time_msg(now), bow.FRAME_BASE
            twist = msg.twist
        else:
            msg = twist = Twist()
        twist.linear.x, twist.angular.z = float(u[14]), float(u[15])
        self.pub_base.publish(msg)
        self.pub_arm.publish(Float64MultiArray(data=[float(x) for x in u[:14]]))

    def _zero(self, now: float, reason: str) -> None:
        self._publish(now, np.zeros(16))
        self.counts["zero_commands"] += 1
        if self.mode != "holding":
            self.get_logger().info(f"commanding zero: {reason}")
        self.mode, self.reason = "holding", reason

    def _publish_diagnostics(self) -> None:
        ok = self.mode == "tracking" and not self.counts["qp_failures"]
        level = DiagnosticStatus.OK if ok else DiagnosticStatus.WARN
        message = self.mode + (f": {self.reason}" if self.reason else "")
        values = dict(self.counts, mode=self.mode, qp_status=self.qp_status, qp_solve_us=f"{self.solve_us:.0f}",
                      tick_us=f"{self.tick_us:.0f}", joint_limit_margin_min_rad=f"{self.margin:.4f}",
                      last_rejection=self.last_rejection, robot_model=self.model.source,
                      robot_description_rejected=self.model.rejected, **self.deadlines.values(),
                      **gc_pauses.pauses().values())
        self.pub_diag.publish(ros_io.status_msg(f"{self.get_name()}: whole-body QP", "bow", level, message,
                                                values, self.get_clock().now().to_msg()))


def main(args=None) -> int:
    """``ros2 run bow_cloth_control wholebody_qp`` / ``bow-wholebody-qp``."""
    return run(WholeBodyQpNode, "wholebody_qp", args)


if __name__ == "__main__":
    sys.exit(main())
