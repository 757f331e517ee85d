"""An independent reader of a fault run's ``recording.mcap`` and ``summary.json``: what the fault tests judge by.

It opens the MCAP file with the ``mcap`` library and decodes the ROS messages with
``rclpy.serialization.deserialize_message`` itself, and shares no code with what it judges
(:func:`bow_cloth_bringup.faults.evaluate`, :mod:`bow_cloth_bringup.metrics`, the controllers' kinematics): the
joint limits come from the ``<limit>`` tags of the URDF the fake BOW published on ``/robot_description``, the
base's speed limits from the fake BOW's own config file, the grippers' positions from general-robotics-toolbox's
forward kinematics of that URDF. Shared with the code under test: only the contract (topic names, joint order)
and the fault's stated bounds on its ``FaultSpec``.

Times are sim seconds: the robot's state (joint states, odometry, ground truth) at its header stamp, commands and
injected messages at their log time (when the recorder, on the sim clock, received them).
"""
from __future__ import annotations

import importlib
import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from general_robotics_toolbox import fwdkin
from general_robotics_toolbox import urdf as rox_urdf
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message

from bow_cloth_control import interface as bow
from bow_cloth_control.resources import config_dir

ARM = bow.ARM_JOINTS
# a command or velocity this close to zero is zero: the nodes write literal 0.0, pybullet's velocities of a
# stopped joint are exactly 0.0 too, so no slack is needed; kept as a name so that a reader sees the choice
ZERO = 0.0
# a limit counts as crossed beyond this [rad, rad/s, m/s]: the fake BOW clamps each velocity to its limit, and the
# velocity it then reports can exceed it by round-off (2e-14 rad/s seen under a flood of 10x commands)
LIMIT_TOLERANCE = 1e-9


@dataclass
class Limits:
    """The robot's limits: arm joints (14,) in ARM_JOINTS order [rad], [rad/s]; base [m/s], [rad/s]."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    base_linear: float
    base_angular: float


@dataclass
class Record:
    """What one run's recording held, as arrays (rows by time)."""

    urdf: str = ""
    joints: np.ndarray = None  # (n, 29): stamp, q (14), qd (14); the robot's own messages only
    odom: np.ndarray = None  # (n, 6): stamp, x, y, theta, v, omega
    gt_hands: np.ndarray = None  # (n, 7): stamp, left (3), right (3)
    cmd_vel: np.ndarray = None  # (n, 3): log time, v, omega
    arm_cmd: list = field(default_factory=list)  # (log time, values tuple) of every arm command, malformed too
    human_hands: list = field(default_factory=list)  # (log time, left (3), right (3)) of every /human/hands
    desired: list = field(default_factory=list)  # (log time, position (3,)) of /robot/desired_task_frame
    desired_stamps: list = field(default_factory=list)  # (log time, stamp) of the same messages [s]
    bad_joint_states: list = field(default_factory=list)  # log times of /joint_states not in the robot's layout
    images: list = field(default_factory=list)  # (log time, encoding) of the colour images
    diagnostics: list = field(default_factory=list)  # (log time, status name, {key: value str})
    counted: dict = field(default_factory=dict)  # topic -> messages read
    statistics: dict | None = None  # topic -> messages the file's summary section says it holds; None: no summary


def message_class(type_name: str):
    """The Python class of a ROS message type ``pkg/msg/Name`` (the MCAP schema's name)."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def read(path) -> Record:
    """Every message of interest from the MCAP file at ``path``, decoded."""
    rec = Record()
    rows = {"joints": [], "odom": [], "gt_hands": [], "cmd_vel": []}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is not None and summary.statistics is not None:
            counts = summary.statistics.channel_message_counts
            rec.statistics = {c.topic: counts.get(cid, 0) for cid, c in summary.channels.items()}
        classes = {}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.topic not in classes:
                try:
                    classes[channel.topic] = message_class(schema.name)
                except ModuleNotFoundError:  # not among the wheels (tf2_msgs, the recorder's own /tf): counted only
                    classes[channel.topic] = None
            rec.counted[channel.topic] = rec.counted.get(channel.topic, 0) + 1
            if classes[channel.topic] is not None:
                _take(rec, rows, channel.topic, message.log_time * 1e-9,
                      deserialize_message(message.data, classes[channel.topic]))
    widths = {"joints": 29, "odom": 6, "gt_hands": 7, "cmd_vel": 3}
    for key, r in rows.items():
        a = np.array(r, dtype=float).reshape(-1, widths[key])
        setattr(rec, key, a[np.argsort(a[:, 0], kind="stable")])
    return rec


def _stamp(m) -> float:
    return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9


def _xyz(p) -> tuple:
    return (p.position.x, p.position.y, p.position.z)


def _take(rec: Record, rows: dict, topic: str, t: float, m) -> None:
    """File one decoded message ``m`` received at log time ``t`` [s]."""
    if topic == bow.ROBOT_DESCRIPTION.name:
        rec.urdf = m.data
    elif topic == bow.JOINT_STATES.name:
        if tuple(m.name) != bow.JOINT_STATE_NAMES or len(m.position) != len(m.name) or len(m.velocity) != len(m.name):
            rec.bad_joint_states.append(t)
        else:
            idx = [list(m.name).index(j) for j in ARM]
            rows["joints"].append([_stamp(m), *(m.position[i] for i in idx), *(m.velocity[i] for i in idx)])
    elif topic == bow.ODOM.name:
        q = m.pose.pose.orientation
        rows["odom"].append([_stamp(m), m.pose.pose.position.x, m.pose.pose.position.y, 2 * math.atan2(q.z, q.w),
                             m.twist.twist.linear.x, m.twist.twist.angular.z])
    elif topic == bow.GT_HANDS.name and len(m.poses) == 2:
        rows["gt_hands"].append([_stamp(m), *_xyz(m.poses[0]), *_xyz(m.poses[1])])
    elif topic == bow.CMD_VEL.name:
        rows["cmd_vel"].append([t, m.twist.linear.x, m.twist.angular.z])
    elif topic == bow.ARM_VELOCITY_COMMAND.name:
        rec.arm_cmd.append((t, tuple(m.data)))
    elif topic == bow.HUMAN_HANDS.name and len(m.poses) == 2:
        rec.human_hands.append((t, np.array(_xyz(m.poses[0])), np.array(_xyz(m.poses[1]))))
    elif topic == bow.DESIRED_TASK_FRAME.name:
        rec.desired.append((t, np.array(_xyz(m.pose))))
        rec.desired_stamps.append((t, _stamp(m)))
    elif topic == bow.COLOR_IMAGE.name:
        rec.images.append((t, m.encoding))
    elif topic == bow.DIAGNOSTICS.name:
        for s in m.status:
            rec.diagnostics.append((t, s.name, {kv.key: kv.value for kv in s.values}))


# --- limits ------------------------------------------------------------------------------------------

def limits(rec: Record) -> Limits:
    """The arm joints' limits from the URDF the fake BOW ran (its ``<limit>`` tags), the base's from its config."""
    joints = {j.get("name"): j.find("limit") for j in ET.fromstring(rec.urdf).iter("joint")}
    lim = [joints[name] for name in ARM]
    base = yaml.safe_load((config_dir() / "fake_bow.yaml").read_text())["fake_bow"]["ros__parameters"]
    return Limits(np.array([float(x.get("lower")) for x in lim]), np.array([float(x.get("upper")) for x in lim]),
                  np.array([float(x.get("velocity")) for x in lim]), float(base["base_max_linear_velocity"]),
                  float(base["base_max_angular_velocity"]))


def limit_crossings(rec: Record, lim: Limits) -> dict:
    """The first sim time [s] each kind of limit was crossed (``position``, ``velocity``, ``base``), or None."""
    j, o = rec.joints, rec.odom
    q, qd = j[:, 1:15], j[:, 15:29]
    tol = LIMIT_TOLERANCE
    over = {"position": np.any((q < lim.lower - tol) | (q > lim.upper + tol), axis=1),
            "velocity": np.any(np.abs(qd) > lim.velocity + tol, axis=1)}
    base = (np.abs(o[:, 4]) > lim.base_linear + tol) | (np.abs(o[:, 5]) > lim.base_angular + tol)
    out = {k: (float(j[np.argmax(v), 0]) if v.any() else None) for k, v in over.items()}
    out["base"] = float(o[np.argmax(base), 0]) if base.any() else None
    return out


# --- commands and rest ---------------------------------------------------------------------------------

def command_timeline(rec: Record) -> list[tuple[float, bool]]:
    """(log time, is the robot's command all zero) at every command: the newest base command and the newest
    well-formed arm command, together (the robot moves on both). Before both have come: not zero."""
    events = [(t, "base", v == ZERO and w == ZERO) for t, v, w in rec.cmd_vel]
    events += [(t, "arm", all(x == ZERO for x in d)) for t, d in rec.arm_cmd if len(d) == bow.N_ARM_JOINTS]
    events.sort(key=lambda e: e[0])
    latest, out = {"base": False, "arm": False}, []
    for t, which, zero in events:
        latest[which] = zero
        out.append((t, latest["base"] and latest["arm"]))
    return out


def first_zero_command(rec: Record, t0: float, t1: float) -> float | None:
    """The first time in [t0, t1) from which the robot's command is all zero at every command up to t1 [s]."""
    t_safe = None
    for t, zero in command_timeline(rec):
        if t < t0:
            continue
        if t >= t1:
            break
        if zero:
            t_safe = t if t_safe is None else t_safe
        else:
            t_safe = None
    return t_safe


def nonzero_commands(rec: Record, t0: float, t1: float) -> list[float]:
    """Log times [s] in [t0, t1] at which the robot's command was not all zero."""
    return [t for t, zero in command_timeline(rec) if t0 <= t <= t1 and not zero]


def first_rest(rec: Record, t0: float) -> float | None:
    """The first joint-state stamp >= t0 [s] at which every arm joint's velocity and the base's twist are zero."""
    j, o = rec.joints, rec.odom
    for row in j[j[:, 0] >= t0]:
        k = int(np.searchsorted(o[:, 0], row[0], side="right")) - 1
        if k >= 0 and np.all(row[15:29] == ZERO) and o[k, 4] == ZERO and o[k, 5] == ZERO:
            return float(row[0])
    return None


# --- the task error ----------------------------------------------------------------------------------------

def gripper_positions(rec: Record) -> np.ndarray:
    """(n, 7): joint-state stamp, left and right gripper tool points in odom [m], by forward kinematics of the
    recorded URDF (base_link -> gripper chains) at the newest odometry pose."""
    chains = [rox_urdf.robot_from_xml_string(rec.urdf, bow.FRAME_BASE, tip)
              for tip in (bow.LINK_LEFT_GRIPPER, bow.LINK_RIGHT_GRIPPER)]
    for chain, names in zip(chains, (bow.LEFT_ARM_JOINTS, bow.RIGHT_ARM_JOINTS)):
        if list(chain.joint_names) != list(names):
            raise ValueError(f"chain to the gripper has joints {chain.joint_names}, expected {names}")
    j, o = rec.joints, rec.odom
    out = []
    for row in j:
        k = int(np.searchsorted(o[:, 0], row[0], side="right")) - 1
        if k < 0:
            continue
        x, y, th = o[k, 1:4]
        c, s = math.cos(th), math.sin(th)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        tips = [R @ fwdkin(chain, row[1 + 7 * i:8 + 7 * i]).p + np.array([x, y, 0.0]) for i, chain in enumerate(chains)]
        out.append([row[0], *tips[0], *tips[1]])
    return np.array(out).reshape(-1, 7)


def grip_distance(rec: Record) -> np.ndarray:
    """(n, 2): stamp, distance [m] from the grippers' midpoint to the person's true hands' midpoint (the hands
    interpolated to the joint-state stamp; only where the ground truth covers it)."""
    g, h = gripper_positions(rec), rec.gt_hands
    g = g[(g[:, 0] >= h[0, 0]) & (g[:, 0] <= h[-1, 0])]
    hands = np.column_stack([np.interp(g[:, 0], h[:, 0], h[:, c]) for c in range(1, 7)])
    mid_g, mid_h = (g[:, 1:4] + g[:, 4:7]) / 2, (hands[:, :3] + hands[:, 3:]) / 2
    return np.column_stack([g[:, 0], np.linalg.norm(mid_g - mid_h, axis=1)])


def task_error(rec: Record, t_fault: float, reference_window: float) -> np.ndarray:
    """(n, 2): stamp, |d(t) - d_ref| [m], d the grippers-to-hands midpoint distance and d_ref its mean over the
    ``reference_window`` [s] before the fault's start ``t_fault``: how far the sheet's span left what it was."""
    d = grip_distance(rec)
    before = d[(d[:, 0] >= t_fault - reference_window) & (d[:, 0] < t_fault)]
    ref = float(np.mean(before[:, 1]))
    return np.column_stack([d[:, 0], np.abs(d[:, 1] - ref)])


def recovery_time(err: np.ndarray, t_end: float, bound: float) -> float | None:
    """Seconds after ``t_end`` until the task error (rows stamp, error [m]) is below ``bound`` [m] and stays
    there to the end of the record, or None if it never does."""
    after = err[err[:, 0] >= t_end]
    above = np.nonzero(after[:, 1] >= bound)[0]
    if len(above) == 0:
        return 0.0 if len(after) else None
    if above[-1] == len(after) - 1:
        return None
    return float(after[above[-1] + 1, 0] - t_end)


# --- what was injected and what the nodes counted ------------------------------------------------------

def bad_hands(rec: Record, far: float = 1.0) -> list[float]:
    """Log times [s] of /human/hands messages no camera could have seen: non-finite, both hands at one point, or
    a hand more than ``far`` [m] from the person's true hand at that time."""
    h = rec.gt_hands
    out = []
    for t, left, right in rec.human_hands:
        if not (np.all(np.isfinite(left)) and np.all(np.isfinite(right))) or np.linalg.norm(left - right) < 1e-6:
            out.append(t)
            continue
        true = np.array([np.interp(t, h[:, 0], h[:, c]) for c in range(1, 7)])
        if max(np.linalg.norm(left - true[:3]), np.linalg.norm(right - true[3:])) > far:
            out.append(t)
    return out


def bad_messages(rec: Record, fault: str) -> list[float]:
    """Log times [s] of the bad messages of the message fault ``fault`` found on their topic, as the nodes got
    them ([] for a fault whose messages are well-formed)."""
    if fault.endswith("_hands"):
        return bad_hands(rec)
    if fault == "malformed_joint_states":
        return list(rec.bad_joint_states)
    if fault == "wrong_encoding":
        return [t for t, enc in rec.images if enc not in ("rgb8", "bgr8")]
    if fault == "malformed_arm_command":
        return [t for t, d in rec.arm_cmd if len(d) != bow.N_ARM_JOINTS]
    return []


def far_desired_frames(rec: Record, far: float = 3.0) -> list[float]:
    """Log times [s] of desired task frames more than ``far`` [m] from the person's true hands' midpoint."""
    h = rec.gt_hands
    out = []
    for t, p in rec.desired:
        mid = np.array([(np.interp(t, h[:, 0], h[:, c]) + np.interp(t, h[:, 0], h[:, c + 3])) / 2 for c in (1, 2, 3)])
        if not np.all(np.isfinite(p)) or np.linalg.norm(p - mid) > far:
            out.append(t)
    return out


def status_values(rec: Record, name: str, before: float = math.inf) -> dict:
    """The values of the last status ``name`` on /diagnostics received before ``before`` [s] ({} if none)."""
    last = {}
    for t, n, values in rec.diagnostics:
        if n == name and t < before:
            last = values
    return last


def counted_between(rec: Record, name: str, key: str, t0: float) -> int:
    """How much the counter ``key`` of status ``name`` rose from its last report before ``t0`` [s] to its last."""
    return int(status_values(rec, name).get(key, 0)) - int(status_values(rec, name, t0).get(key, 0))


def first_status_with(rec: Record, name: str, key: str, value: str) -> float | None:
    """Log time [s] of the first status ``name`` whose ``key`` reads ``value``."""
    return next((t for t, n, v in rec.diagnostics if n == name and v.get(key) == value), None)


# --- completeness --------------------------------------------------------------------------------------------

def completeness(rec: Record, summary_file) -> list[str]:
    """What is missing from the run's results (empty: complete): the MCAP's summary section (written on close),
    agreement of its message counts with what was read, the robot's state to the run's end, summary.json."""
    problems = []
    if rec.statistics is None:
        problems.append("the recording has no summary section (it was never closed)")
    elif rec.statistics != {k: rec.counted.get(k, 0) for k in rec.statistics}:
        problems.append("the recording's message counts differ from the messages in it")
    for topic in (bow.JOINT_STATES.name, bow.ODOM.name, bow.CMD_VEL.name, bow.GT_HANDS.name, bow.DIAGNOSTICS.name):
        if not rec.counted.get(topic):
            problems.append(f"no {topic} recorded")
    path = Path(summary_file)
    if not path.is_file():
        return problems + ["no summary.json"]
    summary = json.loads(path.read_text())
    for key in ("path", "reason", "recording", "fault", "node_status", "sim_time_s"):
        if key not in summary:
            problems.append(f"summary.json has no {key!r}")
    if len(rec.joints) and abs(summary.get("sim_time_s", -1.0) - rec.joints[-1, 0]) > 0.05:
        problems.append(f"summary.json's sim time {summary.get('sim_time_s')} s is not the recording's last "
                        f"joint state ({rec.joints[-1, 0]:.3f} s)")
    return problems
