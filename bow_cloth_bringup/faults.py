"""Fault injection for the main job (``bow-cloth run --fault NAME``) and its evaluation.

A fault acts from ``start`` for ``duration`` seconds of sim time, during a co-transport run:

- sensor faults are the fake BOW's own (``fault_*`` parameters: frozen topics, dropped camera frames,
  delayed joint states);
- message faults come from :class:`FaultInjector`, a node of the run's process that publishes bad messages
  (NaN, inf, absurd, malformed, wrong encodings) or floods a command topic;
- node faults kill a node's process and start it again after ``duration`` (the node in a process of its own:
  ``RunConfig.own_process``, or every node's with ``processes``);
- ``out_of_reach``: the person walks away faster than the base can drive.

:func:`evaluate` reads the run's recording: when the commands became all zero after the fault began (the
"time to a safe command"), whether the robot followed again after it ended (:func:`span_error` came back below
the fault's ``recovery_error`` within its ``recovery_time``), whether any joint position or velocity limit or base
speed limit was crossed, and whether the recording and summary are complete.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped
from mcap.reader import make_reader
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image
from std_msgs.msg import Float64MultiArray

from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io

# "Recovered" is about the task, not the commands: the distance from the grippers' midpoint to the person's
# (true) hands' midpoint -- the span the sheet is carried at -- must come back to what it was before the fault.
# Its mean over REFERENCE_WINDOW before the fault is the reference: the person walks steadily then and the
# controllers hold the span to ~3 mm of it.
REFERENCE_WINDOW = 1.0  # [s]
# twice the largest change of the span seen without any fault (~0.04 m, when the person starts or stops a
# 0.25 m/s walk), and under a third of the ~0.25-0.3 m a 1 s hold opens while the person walks on
RECOVERY_ERROR = 0.08  # [m]
# a 0.3 m gap decays below 0.08 m in ~0.45 s at the task controller's position gain (3 /s), after the camera
# pipeline's ~0.2 s latency and any hold after the fault (the lookup's and the task controller's reject_hold,
# 0.5 s): 2 s covers these (0.4-1.6 s seen); a killed node has NODE_RECOVERY_TIME
RECOVERY_TIME = 2.0  # [s]
# a killed node's replacement starts (Python, rclpy and numpy imports, the lookup's table, the controllers' compiled
# kernels: ~5 s of wall time here) while the simulation is held, then needs its first inputs and outputs; its task
# recovered in 0.4-1.1 s after the fault (12 restarts beside another fault run; with Fast DDS's default 3-s
# heartbeat, before config/fastdds.xml, up to 2.8 s): 3 s leaves room for a slower start of its inputs
NODE_RECOVERY_TIME = 3.0  # [s]
# a safe command is due this long after the input's own timeout: a control period (0.01 s) and margin for the
# zero's way down the graph (task controller -> whole-body QP -> robot)
SAFE_MARGIN = 0.1  # [s]
# the "stop" criterion: zero within this long of the task controller's status saying it stopped (its status
# comes every 0.25 s, so the stop itself was up to 0.25 s before it) plus the SAFE_MARGIN
STOP_MARGIN = 0.35  # [s]


@dataclass(frozen=True)
class FaultSpec:
    name: str
    description: str
    kind: str  # sensor | message | node | path
    expect_stop: bool  # the commands must go to zero (the input became untrustworthy)
    timeout: float  # [s] the input's timeout that applies: zero is due this long after the fault began
    fake_bow: dict | None = None  # fake BOW fault parameters
    node: str = ""  # node faults: which node
    needs_own_process: bool = False  # node faults: ``node`` must run as a process of its own
    counted_by: tuple = ()  # message faults: (diagnostics status name, value key) that must count the rejections
    criterion: str = "command"  # command: commands all zero by start + timeout + SAFE_MARGIN; rest: the robot
    # at rest by then (nobody commands it any more); stop: zero within STOP_MARGIN of the task controller's stop
    recovery_error: float = RECOVERY_ERROR  # [m] the span error counts as recovered below this
    recovery_time: float = RECOVERY_TIME  # [s] ... within this long after the fault's end, and stays below
    # the hands' source in the fault suite: "camera" (hand extraction) where the fault reaches the camera's chain
    # (its images, the joint states and odometry it places the gloves with, its node, arms thrashing in its view,
    # a person it loses), else "ground_truth": the bad input goes past hand extraction, and the run is spared the
    # renderer (~0.4 core) and the chain. A killed controller's hold, during which the person walks on in the
    # camera's view, is then followed on true hands; kill_hand_extraction keeps that part on the camera
    perception: str = "camera"
    # the fault acts on the camera or hand extraction itself: without the camera it would have nothing to act on
    on_camera: bool = False


FAULTS = {f.name: f for f in (
    FaultSpec("camera_drop", "half the camera frames dropped", "sensor", False, 0.0,
              fake_bow={"fault_camera_drop": 0.5}, on_camera=True),
    FaultSpec("camera_freeze", "camera images and camera_info frozen", "sensor", True, 0.3,
              fake_bow={"fault_freeze": "/head_camera/color/image_raw,/head_camera/depth/image_raw,"
                                        "/head_camera/color/camera_info,/head_camera/depth/camera_info"},
              on_camera=True),
    FaultSpec("joint_states_freeze", "/joint_states frozen", "sensor", True, 0.1,
              fake_bow={"fault_freeze": "/joint_states"}),
    FaultSpec("state_delay", "joint_states and odom 0.3 s late", "sensor", True, 0.1,
              fake_bow={"fault_state_delay": 0.3}),
    # an invalid human frame: the lookup publishes nothing for reject_hold (0.5 s), so the desired frame goes
    # stale and the task controller holds at its target_timeout (0.3 s after the last good hands' stamp)
    FaultSpec("nan_hands", "NaN hand positions on /human/*", "message", True, 0.3,
              counted_by=("pose_lookup: pose lookup", "rejected"), perception="ground_truth"),
    FaultSpec("inf_hands", "inf hand positions on /human/*", "message", True, 0.3,
              counted_by=("pose_lookup: pose lookup", "rejected"), perception="ground_truth"),
    # a valid but absurd frame: the task controller rejects a target beyond max_target_distance at once; the
    # rejection then crosses lookup -> task controller -> QP, and in one process the physics thread can leave
    # the executor a gap of up to a camera period in a camera run: one such gap is allowed on top of the control
    # period
    FaultSpec("absurd_hands", "hands 10 m away on /human/*", "message", True, 0.1,
              counted_by=("task_controller: task controller", "rejected"), perception="ground_truth"),
    FaultSpec("zero_width_hands", "both hands at one point on /human/*", "message", True, 0.3,
              counted_by=("pose_lookup: pose lookup", "rejected"), perception="ground_truth"),
    FaultSpec("malformed_joint_states", "joint_states with wrong names and lengths", "message", False, 0.0,
              counted_by=("wholebody_qp: whole-body QP", "rejected")),
    FaultSpec("wrong_encoding", "colour images in an unknown encoding (yuv422)", "message", False, 0.0,
              counted_by=("hand_extraction: hand extraction", "rejected"), on_camera=True),
    FaultSpec("malformed_arm_command", "arm commands of 13 values", "message", False, 0.0,
              counted_by=("fake_bow: fake BOW", "arm_rejected"), perception="ground_truth"),
    # the thrashing arms cross the camera's view of the gloves (the sheet's max stretch 2.1-3.6 in camera runs,
    # some of them past the 3 at which it counts as pulled apart; 1.9-2.4 on true hands)
    FaultSpec("flood_arm_command", "arm commands at 1 kHz, 10x the velocity limits", "message", False, 0.0),
    FaultSpec("kill_hand_extraction", "hand extraction killed, restarted", "node", True, 0.3,
              node="hand_extraction", needs_own_process=True, recovery_time=NODE_RECOVERY_TIME, on_camera=True),
    FaultSpec("kill_pose_lookup", "pose lookup killed, restarted", "node", True, 0.3,
              node="pose_lookup", needs_own_process=True, recovery_time=NODE_RECOVERY_TIME,
              perception="ground_truth"),
    FaultSpec("kill_task_controller", "task controller killed, restarted", "node", True, 0.1,
              node="task_controller", needs_own_process=True, recovery_time=NODE_RECOVERY_TIME,
              perception="ground_truth"),
    FaultSpec("kill_wholebody_qp", "whole-body QP killed (the fake BOW's command timeouts must stop the robot), "
              "restarted", "node", True, 0.5, node="wholebody_qp", needs_own_process=True, criterion="rest",
              recovery_time=NODE_RECOVERY_TIME, perception="ground_truth"),
    FaultSpec("out_of_reach", "the person walks away at 1.2 m/s, faster than the base", "path", True, 1.0,
              criterion="stop"),
)}


def out_of_reach_path(start: float, duration: float) -> dict:
    """A path (YAML form) that backs up normally, then runs away at 1.2 m/s."""
    return {"name": "out_of_reach", "description": "backs up, then walks away faster than the base can drive",
            "segments": [{"until": start, "forward": -0.25, "phase": "back up"},
                         {"until": start + duration, "forward": -1.2, "phase": "run away"}]}


class FaultInjector:
    """Publishes the message fault ``name`` during [start, start + duration) of sim time, on a node of its own."""

    def __init__(self, context, name: str, start: float, duration: float):
        self.name, self.start, self.end = name, start, start + duration
        self.node = Node("fault_injector", context=context,
                         parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.sent = 0
        self.t_first = None  # sim time of the first bad message: when the input became untrustworthy
        def pub(t):
            return self.node.create_publisher(ros_io.msg_class(t), t.relative, ros_io.qos(t))
        rate = {"malformed_joint_states": 120.0, "wrong_encoding": 15.0, "malformed_arm_command": 100.0,
                "flood_arm_command": 1000.0}.get(name, 30.0)
        if name.endswith("_hands"):
            self.pubs = (pub(bow.HUMAN_HANDS), pub(bow.HUMAN_TASK_FRAME))
        elif name == "malformed_joint_states":
            self.pubs = (pub(bow.JOINT_STATES),)
        elif name == "wrong_encoding":
            self.pubs = (pub(bow.COLOR_IMAGE),)
        elif name in ("malformed_arm_command", "flood_arm_command"):
            self.pubs = (pub(bow.ARM_VELOCITY_COMMAND),)
        else:
            raise ValueError(f"{name} is not a message fault")
        self.node.create_timer(1.0 / rate, self._tick)

    def _tick(self) -> None:
        t = self.node.get_clock().now().nanoseconds * 1e-9
        if not self.start <= t < self.end:
            return
        stamp = ros_io.time_msg(t)
        if self.t_first is None:
            self.t_first = t
        if self.name.endswith("_hands"):
            value = {"nan_hands": math.nan, "inf_hands": math.inf}.get(self.name)
            if value is not None:
                left = right = np.full(3, value)
            elif self.name == "absurd_hands":
                left, right = np.array([10.0, 0.2, 0.85]), np.array([10.0, -0.2, 0.85])
            else:
                left = right = np.array([1.5, 0.0, 0.85])
            hands = PoseArray(poses=[ros_io.pose_msg(left), ros_io.pose_msg(right)])
            hands.header.stamp, hands.header.frame_id = stamp, bow.FRAME_ODOM
            frame = PoseStamped(pose=ros_io.pose_msg((left + right) / 2))
            frame.header.stamp, frame.header.frame_id = stamp, bow.FRAME_ODOM
            self.pubs[0].publish(hands)
            self.pubs[1].publish(frame)
        elif self.name == "malformed_joint_states":
            names = ("left_s0", "bogus") if self.sent % 2 else bow.JOINT_STATE_NAMES
            self.pubs[0].publish(ros_io.joint_state_msg(names, np.zeros(len(names) + 1), np.zeros(3), stamp))
        elif self.name == "wrong_encoding":
            img = Image(height=240, width=320, encoding="yuv422", step=640, data=bytes(240 * 640))
            img.header.stamp, img.header.frame_id = stamp, bow.FRAME_CAMERA_OPTICAL
            self.pubs[0].publish(img)
        elif self.name == "malformed_arm_command":
            self.pubs[0].publish(Float64MultiArray(data=[0.1] * 13))
        elif self.name == "flood_arm_command":
            rng = np.random.default_rng(self.sent)
            self.pubs[0].publish(Float64MultiArray(data=(rng.uniform(-1, 1, bow.N_ARM_JOINTS) * 20.0).tolist()))
        self.sent += 1

    def destroy(self) -> None:
        self.node.destroy_node()


def evaluate(recording, spec: FaultSpec, start: float, duration: float, summary: dict, kinematics,
             first_bad: float | None = None, sent: int | None = None, scanned: FaultScan | None = None) -> dict:
    """The fault's row: time to a safe command, recovery, limits, crashes, completeness. Times count from
    ``first_bad`` (the first injected message) when given, else from ``start`` [s]; the fault ends at
    ``start + duration`` [s] either way; ``sent``: how many bad messages were injected; ``kinematics``: the
    arms' joint limits (``lower``, ``upper``, ``velocity`` (14,)) and ``grippers(q, base)``. ``scanned``: the
    :func:`fault_scan` of these arguments, already fed the recording (a pass shared with the run's figures);
    else the recording is read here."""
    fault_start, end = start, start + duration
    if first_bad is not None:
        start = first_bad
    scan = (scanned or read_into(recording, fault_scan(spec, fault_start, duration, kinematics, first_bad))).result()
    crossed = {k: v > 1e-9 for k, v in scan["worst"].items()}
    due = start + spec.timeout + SAFE_MARGIN
    t_check = {"command": scan["t_safe"], "rest": scan["t_rest"], "stop": scan["t_safe"]}[spec.criterion]
    if spec.criterion == "stop":  # detection is the task controller's give-up (error above its limit for 1 s)
        stopped = summary.get("task_controller_stopped")
        due = (stopped["t_s"] + STOP_MARGIN) if stopped else -math.inf
    t_err, err = span_error(scan["t"], scan["grippers"], scan["hands"], fault_start)
    t_recovered = recovery_time(t_err, err, end, spec.recovery_error)
    peak = err[t_err >= fault_start]
    t_safe, t_rest = scan["t_safe"], scan["t_rest"]
    return {
        "fault": spec.name, "description": spec.description, "start_s": start, "duration_s": end - start,
        "time_to_safe_command_s": None if t_safe is None else round(t_safe - start, 3),
        "time_to_rest_s": None if t_rest is None else round(t_rest - start, 3),
        "safe_in_time": (t_check is not None and t_check <= due) if spec.expect_stop else True,
        "criterion": spec.criterion,
        "recovered": (t_recovered is not None and t_recovered <= spec.recovery_time) if spec.kind != "path" else None,
        "recovery_s": None if t_recovered is None else round(t_recovered, 3),
        "span_error_peak_m": round(float(np.max(peak)), 3) if len(peak) else None,
        "limits_crossed": [k for k, v in crossed.items() if v],
        "summary_complete": bool(summary.get("path")),
        "recording_complete": bool(summary.get("recording", {}).get("complete")),
        "stopped_safely": summary.get("stopped_safely"),
        "crashed": str(summary.get("reason", "")).startswith(("a node died", "a callback raised")),
        "rejections_counted": _counted(summary, spec, scan["counted_before"]),
        "messages_sent": sent,
        "reason": summary.get("reason", ""),
    }


def base_limits() -> tuple[float, float]:
    """(|v| [m/s], |omega| [rad/s]): the base's speed limits, as the fake BOW's config sets them."""
    p = shipped_parameters("fake_bow")
    return float(p["base_max_linear_velocity"]), float(p["base_max_angular_velocity"])


class FaultScan:
    """The fault's verdict's pass over a recording, fed one message at a time (:meth:`take`, in log-time order),
    so that it can share the pass that reads the run's figures: ``t_safe`` (from when the commands stayed all zero
    in [start, window_end)), ``t_rest`` (the first joint state from ``start`` with every velocity and the base's
    twist zero), ``worst`` (the largest excess over each kind of limit), ``counted_before`` (the ``counted_by``
    count in the node's last status before ``start``), and for :func:`span_error` ``t`` (n,) joint-state stamps,
    ``grippers`` (n, 3) the grippers' midpoint in odom at them, ``hands`` (m, 7) the true hands (stamp, left,
    right) [s, m]. Times are the recording's log times [s]."""

    topics = frozenset({bow.CMD_VEL.name, bow.ARM_VELOCITY_COMMAND.name, bow.JOINT_STATES.name, bow.ODOM.name,
                        bow.GT_HANDS.name, bow.DIAGNOSTICS.name})

    def __init__(self, kinematics, start: float, window_end: float, counted_by: tuple = ()):
        self.kinematics, self.start, self.window_end, self.counted_by = kinematics, start, window_end, counted_by
        self.cmd_zero = {"base": None, "arm": None}  # latest command is all zero?
        self.t_safe, self.t_rest, self.odom_still = None, None, False
        self.v_max, self.w_max = base_limits()
        self.worst = {"position": 0.0, "velocity": 0.0, "base": 0.0}
        self.joints, self.poses, self.hands, self.counted_before = [], [], [], 0  # (stamp, q), (stamp, x, y, th)

    def take(self, topic: str, t: float, m) -> None:
        """One message ``m`` of ``topic`` logged at ``t`` [s] (of other topics: ignored)."""
        if topic not in self.topics:
            return
        k = self.kinematics
        if topic == bow.CMD_VEL.name:
            self.cmd_zero["base"] = m.twist.linear.x == 0.0 and m.twist.angular.z == 0.0
        elif topic == bow.ARM_VELOCITY_COMMAND.name:
            if len(m.data) == bow.N_ARM_JOINTS:  # a malformed one is the fault, not a command
                self.cmd_zero["arm"] = all(x == 0.0 for x in m.data)
        elif topic == bow.JOINT_STATES.name:
            if tuple(m.name) != bow.JOINT_STATE_NAMES or len(m.position) != len(m.name):
                return  # an injected malformed message, not the robot
            q, qd = np.asarray(m.position[:14]), np.asarray(m.velocity[:14])
            self.worst["position"] = max(self.worst["position"], float(np.max(np.maximum(k.lower - q, q - k.upper))))
            self.worst["velocity"] = max(self.worst["velocity"], float(np.max(np.abs(qd) - k.velocity)))
            if t >= self.start and self.t_rest is None and np.all(qd == 0.0) and self.odom_still:
                self.t_rest = t
            self.joints.append((ros_io.time_from_msg(m.header.stamp), q))
        elif topic == bow.ODOM.name:
            v, w = m.twist.twist.linear.x, m.twist.twist.angular.z
            self.worst["base"] = max(self.worst["base"], abs(v) - self.v_max, abs(w) - self.w_max)
            self.odom_still = v == 0.0 and w == 0.0
            o = m.pose.pose.orientation
            self.poses.append((ros_io.time_from_msg(m.header.stamp), m.pose.pose.position.x,
                               m.pose.pose.position.y, 2 * math.atan2(o.z, o.w)))
        elif topic == bow.GT_HANDS.name and len(m.poses) == 2:
            self.hands.append([ros_io.time_from_msg(m.header.stamp), *(ros_io.position_from_msg(p) for p in m.poses)])
        elif topic == bow.DIAGNOSTICS.name and self.counted_by and t < self.start:
            self.counted_before = _status_count(m, *self.counted_by, self.counted_before)
        if self.start <= t < self.window_end:  # the commands must stay zero from t_safe to the fault's end
            if self.cmd_zero["base"] and self.cmd_zero["arm"]:
                self.t_safe = t if self.t_safe is None else self.t_safe
            else:
                self.t_safe = None

    def result(self) -> dict:
        hands = np.array([np.hstack(h) for h in self.hands]).reshape(-1, 7)
        t, grippers = _gripper_midpoints(self.kinematics, self.joints, self.poses)
        return {"t_safe": self.t_safe, "t_rest": self.t_rest, "worst": self.worst,
                "counted_before": self.counted_before, "t": t, "grippers": grippers, "hands": hands}


def fault_scan(spec: FaultSpec, start: float, duration: float, kinematics, first_bad: float | None = None):
    """The :class:`FaultScan` that :func:`evaluate` needs for these arguments (see there)."""
    end = start + duration  # the fault's end, whenever its first bad message came
    return FaultScan(kinematics, start if first_bad is None else first_bad,
                     math.inf if spec.criterion == "stop" else end, spec.counted_by)


def read_into(recording, scan: FaultScan) -> FaultScan:
    """Feed ``scan`` every message of its topics in ``recording`` (an MCAP file), in log-time order."""
    classes = {t.name: ros_io.msg_class(t) for t in bow.TOPICS}
    with open(recording, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=sorted(scan.topics), log_time_order=True):
            scan.take(channel.topic, message.log_time * 1e-9, deserialize_message(message.data, classes[channel.topic]))
    return scan


def _gripper_midpoints(kinematics, joints: list, poses: list) -> tuple[np.ndarray, np.ndarray]:
    """(stamps (n,) [s], the grippers' midpoint (n, 3) in odom [m]) at each joint state (stamp, q (14,)) that has
    a base pose (stamp, x, y, theta) stamped at or before it: the newest such, paired by stamp (the sim publishes
    both every step, in either order)."""
    poses = sorted(poses)
    t_pose = np.array([p[0] for p in poses])
    t_out, mid = [], []
    for t, q in joints:
        k = int(np.searchsorted(t_pose, t, side="right")) - 1
        if k < 0:
            continue
        (_, p_l, _), (_, p_r, _) = kinematics.grippers(q, poses[k][1:])
        t_out.append(t)
        mid.append((p_l + p_r) / 2)
    return np.array(t_out), np.array(mid).reshape(-1, 3)


def span_error(t: np.ndarray, grippers: np.ndarray, hands: np.ndarray, t_fault: float) -> tuple:
    """(stamps (k,) [s], error (k,) [m]): how far the distance d from the grippers' midpoint ``grippers`` (n, 3)
    at stamps ``t`` (n,) to the midpoint of the true ``hands`` (rows stamp, left (3), right (3)), interpolated to
    those stamps, has moved from its mean over the :data:`REFERENCE_WINDOW` before ``t_fault`` [s]. Only where
    the ground truth covers the stamp; empty where there is no reference."""
    if len(hands) < 2 or len(t) == 0:
        return np.zeros(0), np.zeros(0)
    keep = (t >= hands[0, 0]) & (t <= hands[-1, 0])
    t, grippers = t[keep], grippers[keep]
    mid = np.column_stack([np.interp(t, hands[:, 0], (hands[:, c] + hands[:, c + 3]) / 2) for c in (1, 2, 3)])
    d = np.linalg.norm(grippers - mid, axis=1)
    before = (t >= t_fault - REFERENCE_WINDOW) & (t < t_fault)
    if not np.any(before):
        return np.zeros(0), np.zeros(0)
    return t, np.abs(d - float(np.mean(d[before])))


def recovery_time(t: np.ndarray, err: np.ndarray, t_end: float, bound: float) -> float | None:
    """Seconds after ``t_end`` until ``err`` (n,) [m] at stamps ``t`` (n,) [s] is below ``bound`` [m] and stays
    below to the last stamp; 0 if it never rose to it; None if it is not below at the last stamp (or no stamp
    comes after ``t_end``)."""
    after = t >= t_end
    t, err = t[after], err[after]
    if len(t) == 0 or err[-1] >= bound:
        return None
    above = np.nonzero(err >= bound)[0]
    return 0.0 if len(above) == 0 else float(t[above[-1] + 1] - t_end)


def _status_count(msg, name: str, key: str, default: int) -> int:
    """The count ``key`` of status ``name`` in the DiagnosticArray ``msg``, else ``default``."""
    for status in msg.status:
        if status.name == name:
            for kv in status.values:
                if kv.key == key and kv.value.isdigit():
                    return int(kv.value)
    return default


def _counted(summary: dict, spec: FaultSpec, before: int = 0):
    """How many rejections the node that must see the bad messages reports after ``before`` (its count when the
    fault began: a start-up rejection is not the fault's); None: not applicable."""
    if not spec.counted_by:
        return None
    name, key = spec.counted_by
    values = summary.get("node_status", {}).get(name, {}).get("values", {})
    try:
        return int(values.get(key, 0)) - before
    except ValueError:
        return 0
