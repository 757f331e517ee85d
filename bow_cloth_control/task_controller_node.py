"""The task-controller node (eqs. 5-7): desired robot task frame -> desired gripper twists.

Subscribes to ``/robot/desired_task_frame`` + ``/robot/desired_hands`` (paired by stamp), ``/joint_states``
and ``/odom``; at ``control_rate`` (sim time) publishes ``/task_controller/{left,right}_gripper_twist``
(odom, one shared stamp) and ``/diagnostics``. At start it captures the grippers' orientation offsets
q_RtRl, q_RtRr (eq. 7) from the first robot state. Robot state older than ``input_timeout``, a desired
frame older than ``target_timeout`` (it carries its camera image's stamp), an ERROR from the camera's driver
on ``/diagnostics`` (the status ``camera_status`` names), or rejected input makes the published twists zero in
the same period. A desired frame or hands message not in ``odom`` is rejected
(counted as ``wrong_frame``) like an invalid one. A tracking error that stays above ``give_up_*`` for
``give_up_time`` latches the node in ``stopped`` (zero twists, diagnostics ERROR, the reason logged) until
the error falls below half its limit: the robot stops instead of contorting when it cannot follow (``give_up``;
the paper's controller has no such latch).
``max_linear_speed`` and ``max_angular_speed`` may change while running; the other parameters may not.

    ros2 run bow_cloth_control task_controller --ros-args --params-file config/task_controller.yaml
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from bow_cloth_control import compiled, gc_pauses, ros_io
from bow_cloth_control import interface as bow
from bow_cloth_control.control_clock import ClockWatch, loop_deadlines
from bow_cloth_control.kinematics import BowKinematics
from bow_cloth_control.node_main import run
from bow_cloth_control.node_params import Param, ParameterError, declare_all, guard_updates, params_dataclass
from bow_cloth_control.predictive import PlannerSettings, PredictiveLayer, TwistModel, in_base, planar
from bow_cloth_control.reach import read_reach
from bow_cloth_control.resources import config_file
from bow_cloth_control.robot_model import URDF_PARAM, RobotModel
from bow_cloth_control.robot_state import RobotStateInput, zero_twist_stamped
from bow_cloth_control.task_controller import GiveUpRule, TargetPredictor, TaskController, TaskGains
from bow_cloth_control.task_frame import task_frame

# [s] of wall time for the camera driver's first status: on the robot a renamed driver would switch the hold off
CAMERA_STATUS_WAIT = 5.0

SCHEMA = (
    Param("control_rate", 100.0, "rate of the control loop (sim time)", "Hz", 1.0, 1000.0),
    Param("input_timeout", 0.1, "joint_states/odom older than this (sim time) make the output zero", "s", 0.001, 10.0),
    URDF_PARAM,
    Param("target_timeout", 0.3, "a desired task frame older than this (by its stamp: the camera image it came "
          "from, 15 Hz plus processing) makes the output zero", "s", 0.001, 10.0),
    Param("camera_status", "kinect: Kinect bridge", "the /diagnostics status of the camera's driver: while it is "
          "ERROR the output is zero (its host is gone; frames still on their way are not trusted); '' = none"),
    Param("gain_orientation", 3.0, "K_t for the task frame's orientation (eq. 5)", "1/s", 1e-3, 100.0),
    Param("gain_position", 3.0, "K_t for the task frame's position (eq. 5)", "1/s", 1e-3, 100.0),
    Param("gain_width", 3.0, "K_t for the hand separation (eq. 5)", "1/s", 1e-3, 100.0),
    Param("gain_keep_orientation", 2.0, "K_E of the grippers' orientation law (eq. 7)", "1/s", 1e-3, 100.0),
    Param("feed_forward", True, "add the desired frame's own velocity (estimated from its recent stamped samples) "
          "to eq. 5 and extrapolate it from its camera stamp to now (beyond the paper)"),
    Param("feed_forward_window", 0.3, "samples of the desired frame this recent estimate its velocity", "s",
          0.05, 5.0),
    Param("max_target_distance", 1.0, "a desired frame farther than this from the grippers' task frame is "
          "rejected (absurd input: the robot never lunges at it)", "m", 0.05, 100.0),
    Param("reject_hold", 0.5, "after a rejected desired frame (invalid or out of reach) the output stays zero "
          "this long, even if good frames come in between", "s", 0.0, 60.0),
    Param("give_up", True, "latch a stop (zero twists) when the tracking error stays beyond give_up_* for "
          "give_up_time (beyond the paper)"),
    Param("give_up_position_error", 0.35, "a task-frame position error above this for give_up_time stops the "
          "robot (it cannot follow: the person went where the robot cannot reach)", "m", 0.01, 10.0),
    Param("give_up_orientation_error", 45.0, "the same for the task-frame orientation error", "deg", 1.0, 180.0),
    Param("give_up_time", 1.0, "how long the error must stay above its limit (sim time)", "s", 0.0, 60.0),
    Param("predict", True, "the predictive layer (beyond the paper): plan the base over a horizon from the desired "
          "frame's predicted motion and the arms' reach, published on /task_controller/base_plan for the QP"),
    Param("predict_rate", 10.0, "how often the plan is solved", "Hz", 0.5, 100.0),
    Param("predict_horizon", 2.0, "how far the plan looks ahead", "s", 0.2, 10.0),
    Param("predict_step", 0.2, "the plan's time step", "s", 0.01, 1.0),
    Param("predict_window", 1.0, "desired frames this recent fit the person's constant twist", "s", 0.1, 10.0),
    Param("predict_max_residual", 0.03, "a twist that misses the recent desired frames by more than this (RMS) "
          "explains nothing: no prediction", "m", 0.001, 1.0),
    Param("predict_keep_out", 0.8, "the plan keeps base_link this far from the person's hands", "m", 0.0, 5.0),
    Param("predict_hands_ahead", 0.3, "the person's hands are this far ahead of the desired frame (the pose "
          "table's distance)", "m", 0.0, 2.0),
    Param("predict_max_linear", 0.8, "the plan's |v| limit (below the QP's, which keeps room to correct)", "m/s",
          0.01, 5.0),
    Param("predict_max_angular", 0.8, "the plan's |omega| limit", "rad/s", 0.01, 10.0),
    Param("reach_file", "", "the arms' reach (boxes per edge yaw); '' = the shipped config/edge_reach.json "
          "(`bow-cloth reach --write`)"),
    Param("max_linear_speed", 1.0, "gripper linear speed limit of the output", "m/s", 0.0, 10.0, dynamic=True),
    Param("max_angular_speed", 2.0, "gripper angular speed limit of the output", "rad/s", 0.0, 20.0,
          dynamic=True),
    Param("diagnostics_period", 1.0, "period of /diagnostics", "s", 0.05, 60.0),
)


TaskControllerParams = params_dataclass("TaskControllerParams", SCHEMA)


def clamp_norm(v: np.ndarray, limit: float) -> np.ndarray:
    """``v`` (3,) scaled down to norm ``limit`` if longer (its direction kept), else ``v`` itself."""
    n = float(np.linalg.norm(v))
    return v if n <= limit else v * (limit / n)


def task_gains(p) -> TaskGains:
    """K_t and K_E from the task controller's parameters ``p`` (its parameters object, or any with their names)."""
    return TaskGains(p.gain_orientation, p.gain_position, p.gain_width, p.gain_keep_orientation)


def predictive_layer(p) -> PredictiveLayer:
    """The predictive layer the parameters ``p`` describe (as :func:`task_gains`); a bad setting raises
    ParameterError naming its parameter."""
    if p.predict_step * 2 > p.predict_horizon:
        raise ParameterError(f"parameter 'predict_horizon' = {p.predict_horizon}: cannot hold 2 steps of "
                             f"predict_step {p.predict_step} s (allowed: at least twice predict_step)")
    try:
        reach = read_reach(p.reach_file or config_file("edge_reach.json"))
    except (ValueError, FileNotFoundError) as err:
        raise ParameterError(f"parameter 'reach_file' = {p.reach_file!r}: cannot load the reach ({err})") from None
    settings = PlannerSettings(steps=int(round(p.predict_horizon / p.predict_step)), dt=p.predict_step,
                               max_linear=p.predict_max_linear, max_angular=p.predict_max_angular,
                               keep_out=p.predict_keep_out)
    model = TwistModel(p.predict_window, max_residual=p.predict_max_residual)
    return PredictiveLayer(reach, settings, p.predict_rate, model, p.predict_hands_ahead)


class TaskControllerNode(Node):
    def __init__(self, *, context=None, node_name: str = "task_controller", **kwargs):
        super().__init__(node_name, context=context, **kwargs)
        self.params = TaskControllerParams(**declare_all(self, SCHEMA))
        p = self.params
        guard_updates(self, SCHEMA, self._on_param_change)
        self.model = RobotModel(self, p.urdf_path, self._build_model)
        self._build_model(self.model.file)
        self.state = RobotStateInput(self, p.input_timeout, self._reject)
        self._pair = ros_io.StampPair(self._on_desired)
        self.desired, self.t_desired = None, -math.inf
        self.predictor = TargetPredictor(p.feed_forward_window, p.target_timeout)
        self.counts = {"ticks": 0, "zero_outputs": 0, "rejected": 0, "wrong_frame": 0, "give_ups": 0}
        self.mode, self.reason, self.last = "waiting", "", None
        # [s] the tick at which the mode last changed, on the node's clock: a reader of the status can tell how
        # long a hold lasted at tick resolution, not at the status's period
        self.mode_since, self._tick_now = self._now(), self._now()
        self.last_rejection = ""  # kept apart from `reason`, which the next zero output overwrites
        self.give_up = GiveUpRule(p.give_up_position_error, p.give_up_orientation_error, p.give_up_time)
        self.t_rejected = -math.inf  # sim time of the last rejected desired frame
        self._tick_time = 0.0
        def sub(t, cb):
            return self.create_subscription(ros_io.msg_class(t), t.relative, cb, ros_io.qos(t))
        sub(bow.DESIRED_TASK_FRAME, lambda m: self._on_target_part(0, m, "desired task frame"))
        sub(bow.DESIRED_HANDS, lambda m: self._on_target_part(1, m, "desired hands"))
        self.camera_error = ""  # the camera driver's ERROR message while it reports one
        self.camera_seen = False  # a status named camera_status has come
        self._camera_warned = False
        if p.camera_status:
            sub(bow.DIAGNOSTICS, self._on_diagnostics)
            # on sim time the camera is a simulator's, which need not have a driver of its own that says so
            if not self.get_parameter("use_sim_time").value:
                self._camera_check = self.create_timer(CAMERA_STATUS_WAIT, self._check_camera_status,
                                                       clock=Clock(clock_type=ClockType.STEADY_TIME))
        def pub(t):
            return self.create_publisher(ros_io.msg_class(t), t.relative, ros_io.qos(t))
        self.pub_left, self.pub_right = pub(bow.LEFT_GRIPPER_TWIST), pub(bow.RIGHT_GRIPPER_TWIST)
        self.pub_diag = pub(bow.DIAGNOSTICS)
        self.predictive = self._make_predictive() if p.predict else None
        self.pub_plan = pub(bow.BASE_PLAN) if p.predict else None
        self.deadlines = loop_deadlines(self, 1.0 / p.control_rate)
        self.create_timer(1.0 / p.control_rate, self._tick)
        self.clock_watch = ClockWatch(self)
        self.create_timer(p.diagnostics_period, self._publish_diagnostics)
        note = compiled.compile_note(self.kin.kernel_load_s)
        if note:
            self.get_logger().info(note)
        self.get_logger().info(f"task controller at {p.control_rate:g} Hz, K_t = ({p.gain_orientation}, "
                               f"{p.gain_position}, {p.gain_width}), K_E = {p.gain_keep_orientation}, "
                               f"feed-forward {'on' if p.feed_forward else 'off'}")

    def _make_predictive(self) -> PredictiveLayer:
        return predictive_layer(self.params)

    def _reject(self, reason: str) -> None:
        self.counts["rejected"] += 1
        self.reason = self.last_rejection = reason
        self.get_logger().warning(reason, throttle_duration_sec=2.0)

    def _on_param_change(self, name: str, value) -> None:
        """A guarded runtime update (only the speed limits are dynamic): the next tick uses it."""
        self.params = dataclasses.replace(self.params, **{name: value})
        self.get_logger().info(f"parameter {name} = {value}")

    def _reject_desired(self, reason: str) -> None:
        self.desired = None  # never act on an older target once a bad one came
        self.predictor.reset()
        if self.predictive is not None:
            self.predictive.reset("a desired frame was rejected")
        self.t_rejected = self._now()
        self._reject(reason)

    def _on_target_part(self, index: int, msg, what: str) -> None:
        """One half of the desired (frame, hands) pair; checked for its frame before it is paired."""
        try:
            ros_io.require_frame(msg, bow.FRAME_ODOM, what)
        except ros_io.WrongFrame as err:
            self.counts["wrong_frame"] += 1
            return self._reject_desired(f"{what} rejected: {err}")
        self._pair.put(index, msg)

    def _on_diagnostics(self, msg) -> None:
        """The camera driver's status, if ``msg`` holds it: its message while it is ERROR, else ''."""
        for status in msg.status:
            if status.name == self.params.camera_status:
                if not self.camera_seen and self._camera_warned:
                    self.get_logger().info(f"/diagnostics status {status.name!r} came: the hold on its ERROR acts")
                self.camera_seen = True
                self.camera_error = (status.message or "error") if status.level == DiagnosticStatus.ERROR else ""

    def _check_camera_status(self) -> None:
        """Once, CAMERA_STATUS_WAIT after the start: say so if the camera driver's status never came."""
        self._camera_check.cancel()
        if not self.camera_seen:
            self._camera_warned = True
            self.get_logger().warning(
                f"no /diagnostics status named {self.params.camera_status!r} in {CAMERA_STATUS_WAIT:g} s: the hold "
                f"on the camera driver's ERROR cannot act (set camera_status to its status name, or '' for none)")

    def _on_desired(self, f, h) -> None:
        try:
            self.desired = ros_io.desired_frame_from_msgs(f, h)
        except ros_io.RejectedInput as err:
            return self._reject_desired(f"desired task frame rejected: {err}")
        self.t_desired = ros_io.time_from_msg(f.header.stamp)
        self.predictor.add(self.t_desired, self.desired)
        if self.predictive is not None:
            self.predictive.add(self.t_desired, self.desired)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _build_model(self, urdf_file: str) -> None:
        """Kinematics from the robot model in ``urdf_file``, and a controller that captures the grippers'
        orientation offsets (eq. 7) on it at its next tick."""
        p = self.params
        self.kin = BowKinematics(urdf_file)
        self.controller = TaskController(task_gains(p))

    def _tick(self) -> None:
        t0 = time.perf_counter()
        now = self._tick_now = self._now()
        self.deadlines.tick(now)
        stamp = ros_io.time_msg(now)
        self.counts["ticks"] += 1
        state, why = self.state.latest(now)
        if state is not None and not self.controller.ready:
            q, base = state
            (R_l, p_l, _), (R_r, p_r, _) = self.kin.grippers(q, base)
            self.controller.capture(R_l, R_r, p_l, p_r)
        if state is None:
            return self._zero(stamp, why)
        if self.camera_error:
            return self._zero(stamp, f"the camera's driver reports: {self.camera_error}")
        if self.desired is None or now - self.t_desired > self.params.target_timeout:
            return self._zero(stamp, "no desired task frame" if self.desired is None else
                              f"desired task frame is {now - self.t_desired:.3f} s old")
        q, base = state
        (R_l, p_l, _), (R_r, p_r, _) = self.kin.grippers(q, base)
        p = self.params
        desired, feed_forward = self.desired, None
        if p.feed_forward:
            predicted = self.predictor.predict(now)
            if predicted is not None:
                desired, feed_forward = predicted
        cmd = self.controller.command(R_l, p_l, R_r, p_r, desired, feed_forward)
        if cmd.position_error > p.max_target_distance:
            self._reject(f"desired task frame {cmd.position_error:.2f} m from the grippers' "
                         f"(max_target_distance {p.max_target_distance} m)")
            self.t_rejected = now
            return self._zero(stamp, "desired task frame out of reach")
        if now < self.t_rejected + p.reject_hold:
            return self._zero(stamp, f"a desired frame was rejected {now - self.t_rejected:.2f} s ago")
        if self._give_up(now, cmd):
            return self._zero(stamp, self.give_up.reason, mode="stopped")
        self._publish_plan(now, stamp)
        for pub, v, w in ((self.pub_left, cmd.v_left, cmd.omega_left), (self.pub_right, cmd.v_right, cmd.omega_right)):
            msg = zero_twist_stamped(stamp, bow.FRAME_ODOM)
            v, w = clamp_norm(v, p.max_linear_speed), clamp_norm(w, p.max_angular_speed)
            msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = (float(x) for x in v)
            msg.twist.angular.x, msg.twist.angular.y, msg.twist.angular.z = (float(x) for x in w)
            pub.publish(msg)
        self._enter("tracking", "")
        self.last = cmd
        self._tick_time = 0.9 * self._tick_time + 0.1 * (time.perf_counter() - t0)
        self._replan(now, base, p_l, p_r)

    def _publish_plan(self, now: float, stamp) -> None:
        """The plan's base command for now (nothing without a usable plan: the QP then moves the base by the
        reactive law alone)."""
        u = None if self.predictive is None else self.predictive.base_command(now)
        if u is None:
            return
        msg = zero_twist_stamped(stamp, bow.FRAME_BASE)
        msg.twist.linear.x, msg.twist.angular.z = float(u[0]), float(u[1])
        self.pub_plan.publish(msg)

    def _replan(self, now: float, base, p_l: np.ndarray, p_r: np.ndarray) -> None:
        """Re-plan when due, after this tick's outputs are out: a solve (~3 ms) in front of them made the QP's
        tick that late every tenth tick; the next tick's command comes from the new plan."""
        if self.predictive is not None and self.predictive.due(now):  # the edge in base_link only when used
            frame = task_frame(p_l, p_r)
            self.predictive.update(now, base, in_base(base, planar(frame.p, frame.R)))

    def _give_up(self, now: float, cmd) -> bool:
        """Whether the error has been beyond its limit for give_up_time (latched until it halves)."""
        if not self.params.give_up:
            return False
        latched = bool(self.give_up.reason)
        stopped = self.give_up.update(now, cmd.position_error, cmd.orientation_error)
        if self.give_up.released:
            self.get_logger().info("tracking error back within limits: following again")
        elif stopped and not latched:
            self.counts["give_ups"] += 1
            self.last = cmd
            self.get_logger().error(f"stopping the robot: {self.give_up.reason}")
        return stopped

    def _zero(self, stamp, reason: str, mode: str = "holding") -> None:
        for pub in (self.pub_left, self.pub_right):
            pub.publish(zero_twist_stamped(stamp, bow.FRAME_ODOM))
        if self.predictive is not None:
            self.predictive.drop(reason)  # a plan made before the hold assumes a motion that did not happen
        self.counts["zero_outputs"] += 1
        if self.mode != mode and mode == "holding":
            self.get_logger().info(f"holding still: {reason}")
        self._enter(mode, reason)

    def _enter(self, mode: str, reason: str) -> None:
        """This tick's mode, and since when it has held (``mode_since``)."""
        if mode != self.mode:
            self.mode_since = self._tick_now
        self.mode, self.reason = mode, reason

    def _publish_diagnostics(self) -> None:
        level = {"tracking": DiagnosticStatus.OK, "stopped": DiagnosticStatus.ERROR}.get(self.mode,
                                                                                    DiagnosticStatus.WARN)
        message = self.mode + (f": {self.reason}" if self.reason else "")
        values = dict(self.counts, mode=self.mode, mode_since_s=f"{self.mode_since:.4f}",
                      tick_us=f"{self._tick_time * 1e6:.0f}",
                      last_rejection=self.last_rejection, robot_model=self.model.source,
                      robot_description_rejected=self.model.rejected, **self.deadlines.values(),
                      camera_status_seen=self.camera_seen if self.params.camera_status else "not watched",
                      **gc_pauses.pauses().values())
        if self.predictive is not None:
            pr = self.predictive
            values.update(pr.counts, predict="planning" if pr.plan is not None else f"reactive: {pr.reason}",
                          predict_solve_ms_median=f"{np.median(pr.solve_ms):.2f}" if pr.solve_ms else "nan")
        if self.last is not None:
            values.update(position_error_m=f"{self.last.position_error:.4f}",
                          orientation_error_deg=f"{math.degrees(self.last.orientation_error):.3f}",
                          width_error_m=f"{self.last.width_error:.4f}")
        self.pub_diag.publish(ros_io.status_msg(f"{self.get_name()}: task controller", "bow", level, message,
                                                values, self.get_clock().now().to_msg()))


def main(args=None) -> int:
    """``ros2 run bow_cloth_control task_controller`` / ``bow-task-controller``."""
    return run(TaskControllerNode, "task_controller", args)


if __name__ == "__main__":
    sys.exit(main())
