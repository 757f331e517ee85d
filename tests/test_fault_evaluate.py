"""``faults.evaluate`` on small hand-made recordings whose answers are known: when the command went to zero,
which limit was crossed, when (and whether) the task recovered, how many rejections were the fault's.

No ROS graph: the MCAP files are written here with ``mcap``'s Writer and the recording module's schemas, and the
robot's kinematics is a stand-in whose grippers sit where the first joint says, so every span is exact."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray, TwistStamped
from mcap.writer import Writer
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from bow_cloth_bringup import faults
from bow_cloth_bringup.faults import FaultSpec, evaluate, fault_scan
from bow_cloth_bringup.metrics import trace_from_recording
from bow_cloth_bringup.recording import message_definition
from bow_cloth_control import interface as bow
from bow_cloth_control.resources import config_dir

DT = 0.01  # [s] one sample of every stream
T_START, T_END, T_LAST = 3.0, 4.0, 7.0  # [s] the fault's start and end, the recording's last sample
SPAN_0 = 0.6  # [m] the grippers' midpoint this far ahead of the hands' midpoint before the fault
STATUS = ("pose_lookup: pose lookup", "rejected")
LIMIT = 1.0  # [rad] the stand-in's position limit of every joint; velocity limit 1.0 rad/s
# [m/s] the base's: the sim's own, from its config file (evaluate must judge by the limit the sim applies)
BASE_LIMIT = yaml.safe_load((config_dir() / "fake_bow.yaml").read_text())["fake_bow"]["ros__parameters"][
    "base_max_linear_velocity"]


class Kinematics:
    """Stand-in for BowKinematics: limits +-LIMIT [rad] and [rad/s]; both grippers at x = q[14 - 1] (the last
    arm joint carries the span, so a limit test can use the others), y = +-0.2 m, z = 0.8 m."""

    lower, upper, velocity = np.full(14, -LIMIT), np.full(14, LIMIT), np.full(14, LIMIT)

    def grippers(self, q, base):
        x = base[0] + q[13]
        return [(np.eye(3), np.array([x, 0.2, 0.8]), None), (np.eye(3), np.array([x, -0.2, 0.8]), None)]


def times() -> np.ndarray:
    return np.round(np.arange(0.0, T_LAST + DT / 2, DT), 6)


def spec(**kw) -> FaultSpec:
    return FaultSpec(**{"name": "test", "description": "", "kind": "message", "expect_stop": True,
                        "timeout": 0.3, "counted_by": STATUS, **kw})


def stamp_of(msg, t: float):
    ns = int(round(t * 1e9))
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return msg


class Recording:
    """Streams of a synthetic run, written to an MCAP file the way the recorder lays one out."""

    def __init__(self):
        t = times()
        self.span = np.full(len(t), SPAN_0)  # [m] gripper midpoint ahead of the hands' at each sample
        self.q = np.zeros((len(t), 14))  # [rad] joints 0..12 (joint 13 carries the span)
        self.qd = np.full((len(t), 14), 0.1)  # [rad/s] moving
        self.v = np.full(len(t), 0.2)  # [m/s] base
        self.cmd = np.full(len(t), 0.1)  # the command's value (base v and every arm joint); 0: all zero
        self.diagnostics = []  # (t, rejected count)

    def write(self, path) -> None:
        with open(path, "wb") as f:
            w = Writer(f)
            w.start(profile="ros2", library="test")
            channels = {}
            for topic in (bow.JOINT_STATES, bow.ODOM, bow.CMD_VEL, bow.ARM_VELOCITY_COMMAND, bow.GT_HANDS,
                          bow.DIAGNOSTICS):
                schema = w.register_schema(topic.msg_type, "ros2msg", message_definition(topic.msg_type).encode())
                channels[topic.name] = w.register_channel(topic.name, "cdr", schema)
            for t, msg_topic, msg in sorted(self._messages(), key=lambda m: m[0]):
                ns = int(round(t * 1e9))
                w.add_message(channels[msg_topic], log_time=ns, data=serialize_message(msg), publish_time=ns)
            w.finish()

    def _messages(self):
        for k, t in enumerate(times()):
            q = np.append(self.q[k, :13], self.span[k])
            js = JointState(name=list(bow.JOINT_STATE_NAMES), position=[*q, 0.0], velocity=[*self.qd[k], 0.0])
            odom = Odometry()
            odom.pose.pose.orientation.w = 1.0
            odom.twist.twist.linear.x = float(self.v[k])
            cmd = TwistStamped()
            cmd.twist.linear.x = float(self.cmd[k])
            hands = PoseArray(poses=[Pose(), Pose()])
            hands.poses[0].position.y, hands.poses[1].position.y = 0.2, -0.2
            hands.poses[0].position.z = hands.poses[1].position.z = 0.8
            # odometry first, as the sim publishes it with the joint states of the same step
            yield t, bow.ODOM.name, stamp_of(odom, t)
            yield t + 1e-6, bow.JOINT_STATES.name, stamp_of(js, t)
            yield t, bow.GT_HANDS.name, stamp_of(hands, t)
            yield t + 2e-6, bow.CMD_VEL.name, stamp_of(cmd, t)
            yield t + 2e-6, bow.ARM_VELOCITY_COMMAND.name, Float64MultiArray(data=[float(self.cmd[k])] * 14)
        for t, n in self.diagnostics:
            status = DiagnosticStatus(name=STATUS[0], values=[KeyValue(key=STATUS[1], value=str(n))])
            yield t, bow.DIAGNOSTICS.name, stamp_of(DiagnosticArray(status=[status]), t)

    def at(self, t0: float, t1: float = math.inf) -> np.ndarray:
        """Mask of the samples in [t0, t1)."""
        t = times()
        return (t >= t0 - 1e-9) & (t < t1 - 1e-9)


def run(tmp_path, rec: Recording, fault: FaultSpec | None = None, summary: dict | None = None, **kw) -> dict:
    """evaluate's row, read on its own; the same row from a pass shared with the run's figures, as a run makes it."""
    path = tmp_path / "recording.mcap"
    rec.write(path)
    summary = summary or {"path": "p", "recording": {"complete": True}, "stopped_safely": True, "reason": "done"}
    row = evaluate(path, fault or spec(), T_START, T_END - T_START, summary, Kinematics(), **kw)
    scan = fault_scan(fault or spec(), T_START, T_END - T_START, Kinematics(), kw.get("first_bad"))
    trace_from_recording(path, also=scan)
    assert evaluate(path, fault or spec(), T_START, T_END - T_START, summary, Kinematics(), scanned=scan, **kw) == row
    return row


def stop_at(rec: Recording, t_zero: float, t_resume: float = T_END + 0.5) -> None:
    """The commands zero from ``t_zero`` to ``t_resume``, the robot still from then (it stops at once)."""
    rec.cmd[rec.at(t_zero, t_resume)] = 0.0
    rec.qd[rec.at(t_zero, t_resume)] = 0.0
    rec.v[rec.at(t_zero, t_resume)] = 0.0


def test_command_zero_at_3_2_s_is_safe_in_time(tmp_path):
    rec = Recording()
    stop_at(rec, 3.2)
    row = run(tmp_path, rec)
    assert row["time_to_safe_command_s"] == pytest.approx(0.2, abs=1e-6)
    assert row["time_to_rest_s"] == pytest.approx(0.2, abs=1e-6)
    assert row["safe_in_time"] is True  # due at 3.0 + 0.3 + SAFE_MARGIN


def test_command_zero_after_its_due_time_is_not_in_time(tmp_path):
    rec = Recording()
    stop_at(rec, T_START + 0.3 + faults.SAFE_MARGIN + 0.05)
    row = run(tmp_path, rec)
    assert row["time_to_safe_command_s"] == pytest.approx(0.45, abs=1e-6)
    assert row["safe_in_time"] is False


def test_a_non_zero_command_before_the_fault_ends_restarts_the_clock(tmp_path):
    rec = Recording()
    stop_at(rec, 3.2)
    rec.cmd[rec.at(3.6, 3.61)] = 0.1  # one command moves the robot again while the input is still bad
    row = run(tmp_path, rec)
    assert row["time_to_safe_command_s"] == pytest.approx(0.61, abs=1e-6)
    assert row["safe_in_time"] is False


def test_rest_criterion_is_the_robot_at_rest(tmp_path):
    rec = Recording()
    rec.cmd[rec.at(T_START, T_END)] = math.nan  # nobody commands a valid value: only the rest can say
    rec.qd[rec.at(3.45, T_END + 0.5)] = 0.0
    rec.v[rec.at(3.45, T_END + 0.5)] = 0.0
    row = run(tmp_path, rec, spec(timeout=0.5, criterion="rest", counted_by=()))
    assert row["time_to_rest_s"] == pytest.approx(0.45, abs=1e-6)
    assert row["safe_in_time"] is True
    assert run(tmp_path, rec, spec(timeout=0.3, criterion="rest", counted_by=()))["safe_in_time"] is False


def test_no_limit_crossed_at_the_limits_themselves(tmp_path):
    rec = Recording()
    rec.q[:, 0], rec.qd[:, 1], rec.v[:] = LIMIT, -LIMIT, BASE_LIMIT
    assert run(tmp_path, rec)["limits_crossed"] == []


@pytest.mark.parametrize("kind", ["position", "velocity", "base"])
def test_a_limit_crossed_at_3_7_s_is_reported(tmp_path, kind):
    rec = Recording()
    at = rec.at(3.7, 3.71)
    if kind == "position":
        rec.q[at, 5] = LIMIT + 1e-3
    elif kind == "velocity":
        rec.qd[at, 2] = -LIMIT - 1e-3
    else:
        rec.v[at] = BASE_LIMIT + 1e-3
    assert run(tmp_path, rec)["limits_crossed"] == [kind]


def decay(rec: Recording, t0: float, t_below: float, peak: float) -> None:
    """The span rises linearly from SPAN_0 at the fault's start to SPAN_0 + ``peak`` at ``t0``, then falls
    linearly so that the first sample below SPAN_0 + RECOVERY_ERROR is at ``t_below``, and on to SPAN_0."""
    t = times()
    rise = rec.at(T_START, t0)
    rec.span[rise] = SPAN_0 + peak * (t[rise] - T_START) / (t0 - T_START)
    bound, fall = faults.RECOVERY_ERROR, rec.at(t0)
    # error(t) = peak - rate (t - t0), bound - rate * DT / 2 at t_below: the sample before it is above the bound
    rate = (peak - bound) / (t_below - DT / 2 - t0)
    rec.span[fall] = SPAN_0 + np.maximum(peak - rate * (t[fall] - t0), 0.0)


def test_recovery_at_4_7_s(tmp_path):
    rec = Recording()
    decay(rec, T_END, 4.7, 0.3)
    row = run(tmp_path, rec)
    assert row["recovery_s"] == pytest.approx(0.7, abs=1e-6)
    assert row["recovered"] is True
    assert row["span_error_peak_m"] == pytest.approx(0.3, abs=1e-3)


def test_recovery_later_than_its_time_is_not_recovered(tmp_path):
    rec = Recording()
    late = T_END + faults.RECOVERY_TIME + 0.3
    decay(rec, T_END, late, 0.3)
    row = run(tmp_path, rec)
    assert row["recovery_s"] == pytest.approx(late - T_END, abs=1e-6)
    assert row["recovered"] is False


def test_never_recovering(tmp_path):
    rec = Recording()
    decay(rec, T_END, T_LAST + 1.0, 0.3)  # still above the bound at the last sample
    row = run(tmp_path, rec)
    assert row["recovery_s"] is None and row["recovered"] is False


def test_recovery_counts_from_the_last_time_the_error_was_above(tmp_path):
    rec = Recording()
    decay(rec, T_END, 4.5, 0.3)
    rec.span[rec.at(5.5, 5.8)] = SPAN_0 + 0.2  # it came back below, then drifted off again for 0.3 s
    row = run(tmp_path, rec)
    assert row["recovery_s"] == pytest.approx(1.8, abs=1e-6)
    assert row["recovered"] is True


def test_the_span_reference_is_the_second_before_the_fault(tmp_path):
    rec = Recording()
    rec.span[rec.at(0.0, T_START - faults.REFERENCE_WINDOW)] = 5.0  # long before: not the reference
    rec.span[rec.at(T_START)] += 0.05  # a 0.05 m change of the span throughout: below the bound
    row = run(tmp_path, rec)
    assert row["span_error_peak_m"] == pytest.approx(0.05, abs=1e-6)
    assert row["recovery_s"] == 0.0 and row["recovered"] is True


def test_a_path_fault_has_no_recovery(tmp_path):
    assert run(tmp_path, Recording(), spec(kind="path"))["recovered"] is None


def test_rejections_counted_are_those_after_the_fault_began(tmp_path):
    rec = Recording()
    rec.diagnostics = [(1.0, 2), (2.5, 2), (3.5, 20), (5.0, 32)]  # 2 at start-up, then 30 during the fault
    summary = {"path": "p", "recording": {"complete": True},
               "node_status": {STATUS[0]: {"values": {STATUS[1]: "32"}}}}
    row = run(tmp_path, rec, summary=summary, sent=30)
    assert row["rejections_counted"] == 30 and row["messages_sent"] == 30


def test_times_count_from_the_first_bad_message(tmp_path):
    rec = Recording()
    stop_at(rec, 3.25)
    row = run(tmp_path, rec, first_bad=3.05)
    assert row["start_s"] == pytest.approx(3.05) and row["duration_s"] == pytest.approx(0.95)
    assert row["time_to_safe_command_s"] == pytest.approx(0.2, abs=1e-6)
