"""The metrics of a co-transport run, from what its topics carried (pure: numpy arrays in, a dict out).

:class:`RunTrace` holds the time series a run's monitor collected; :func:`compute` turns them into the
``summary.json`` figures, over the whole run and per path phase:

- strain V(p) (eq. 3) and its ratio to the lookup's optimum V* for the person's *true* configuration
  (hand separation and tilt from the ground truth, interpolated in the pose table);
- robot task-frame tracking error against psi_R^d computed from the ground-truth hands through the same
  table (so it contains the perception's latency and error as the robot experiences them), and against the
  desired frame the controller actually received;
- hand-extraction error against ground truth at the camera stamps;
- share of the grippers' linear motion done by the base vs the arms (|J_base u_base| vs |J_arm u_arm|), and
  the share of the wanted grippers' planar motion the base alone could not give (what the path asks of the arms);
- joint-limit margin; end-to-end latency from a camera image to the first base command after it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message

from bow_cloth_bringup.clearance import arm_clearance, base_footprint, person_clearance
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.quaternions import quat_angle
from bow_cloth_control.task_frame import TaskFrame, task_frame
from bow_cloth_planner.start_transient import FINAL_WINDOW, settling_time
from bow_cloth_planner.table import desired_robot_frame, level_frame
from bow_sim_bridge.person import TORSO_RADIUS


@dataclass
class Series:
    """Rows appended as they arrive; ``array()`` stacks them."""

    rows: list = field(default_factory=list)

    def add(self, *values) -> None:
        self.rows.append(np.hstack([np.asarray(v, dtype=float).ravel() for v in values]))

    def array(self, width: int) -> np.ndarray:
        return np.array(self.rows) if self.rows else np.zeros((0, width))


@dataclass
class RunTrace:
    strain: Series = field(default_factory=Series)  # t, V, max stretch, min stretch
    gt_hands: Series = field(default_factory=Series)  # t, left (3), right (3)
    gt_person: Series = field(default_factory=Series)  # t, x, y, theta
    hands: Series = field(default_factory=Series)  # t (image stamp), left (3), right (3): perception
    desired: Series = field(default_factory=Series)  # t stamp, t arrival, p (3), q wxyz (4), w
    joints: Series = field(default_factory=Series)  # t, q (14), qd (14)
    odom: Series = field(default_factory=Series)  # t, x, y, theta, v, omega
    twist_arrivals: Series = field(default_factory=Series)  # t arrival of the task controller's left twist
    cmd_vel: Series = field(default_factory=Series)  # t arrival, v, omega

    WIDTHS = {"strain": 4, "gt_hands": 7, "gt_person": 4, "hands": 7, "desired": 10, "joints": 29, "odom": 6,
              "twist_arrivals": 1, "cmd_vel": 3}

    def arrays(self) -> dict:
        return {k: getattr(self, k).array(w) for k, w in self.WIDTHS.items()}


def trace_from_recording(path, keyframe_times=(), origin: float = 0.0,
                         also=None) -> tuple[RunTrace, dict, tuple | None]:
    """(the series, key frames {t: {"image": (t, rgb), "points": (t, fields)}}, the person's first pose) from a
    run's MCAP recording. Arrival times are the recording's log times (the recorder's clock). Every time is
    taken relative to ``origin`` [s]: the stamp of sim time 0 (0 on the sim clock; the fake BOW's
    ``clock_origin`` on the wall clock). ``also``: another reader sharing the pass (its ``topics``; its
    ``take(topic, log time [s], message)`` gets each of their messages, decoded once for both, in log-time order)."""

    classes = {t.name: ros_io.msg_class(t) for t in bow.TOPICS}
    wanted = {bow.CLOTH_STRAIN.name, bow.GT_HANDS.name, bow.GT_PERSON_POSE.name, bow.HUMAN_HANDS.name,
              bow.DESIRED_TASK_FRAME.name, bow.DESIRED_HANDS.name, bow.JOINT_STATES.name, bow.ODOM.name,
              bow.LEFT_GRIPPER_TWIST.name, bow.CMD_VEL.name, bow.COLOR_IMAGE.name, bow.CLOTH_POINTS.name}
    tr = RunTrace()
    keyframes = {t: {} for t in keyframe_times}
    first_person, index, desired_pose, desired_w, skipped = None, None, {}, {}, 0
    def stamp(m):
        return ros_io.time_from_msg(m.header.stamp) - origin
    shared = also.topics if also is not None else frozenset()
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=sorted(wanted | shared), log_time_order=True):
            topic, arrival = channel.topic, message.log_time * 1e-9 - origin
            if topic in (bow.COLOR_IMAGE.name, bow.CLOTH_POINTS.name):
                slots = [s for tk, s in keyframes.items() if arrival >= tk and topic not in s]
                if not slots and topic not in shared:
                    continue
            m = deserialize_message(message.data, classes[topic])
            if topic in shared:
                also.take(topic, message.log_time * 1e-9, m)
            if topic not in wanted:
                continue
            try:
                if topic == bow.CLOTH_STRAIN.name:
                    tr.strain.add(stamp(m), m.vector.x, m.vector.y, m.vector.z)
                elif topic == bow.GT_HANDS.name and len(m.poses) == 2:
                    tr.gt_hands.add(stamp(m), *(ros_io.position_from_msg(p) for p in m.poses))
                elif topic == bow.GT_PERSON_POSE.name:
                    q = m.pose.orientation
                    row = (stamp(m), m.pose.position.x, m.pose.position.y, 2 * math.atan2(q.z, q.w))
                    tr.gt_person.add(*row)
                    first_person = first_person or row
                elif topic == bow.HUMAN_HANDS.name and len(m.poses) == 2:
                    tr.hands.add(stamp(m), *(ros_io.position_from_msg(p) for p in m.poses))
                elif topic == bow.DESIRED_TASK_FRAME.name:
                    o = m.pose.orientation
                    desired_pose[stamp(m)] = (arrival, ros_io.position_from_msg(m.pose), [o.w, o.x, o.y, o.z])
                elif topic == bow.DESIRED_HANDS.name and len(m.poses) == 2:
                    a, b = (ros_io.position_from_msg(p) for p in m.poses)
                    desired_w[stamp(m)] = float(np.linalg.norm(a - b))
                elif topic == bow.JOINT_STATES.name:
                    if tuple(m.name) != bow.JOINT_STATE_NAMES or len(m.position) != len(m.name):
                        raise ValueError("not the robot's joint states")
                    if index is None:
                        index = [list(m.name).index(j) for j in bow.ARM_JOINTS]
                    pos, vel = np.asarray(m.position), np.asarray(m.velocity)
                    tr.joints.add(stamp(m), pos[index], vel[index] if len(vel) == len(pos) else np.zeros(len(index)))
                elif topic == bow.ODOM.name:
                    q = m.pose.pose.orientation
                    tr.odom.add(stamp(m), m.pose.pose.position.x, m.pose.pose.position.y, 2 * math.atan2(q.z, q.w),
                                m.twist.twist.linear.x, m.twist.twist.angular.z)
                elif topic == bow.LEFT_GRIPPER_TWIST.name:
                    tr.twist_arrivals.add(arrival)
                elif topic == bow.CMD_VEL.name:
                    tr.cmd_vel.add(arrival, m.twist.linear.x, m.twist.angular.z)
                elif topic == bow.COLOR_IMAGE.name:
                    for s in slots:
                        s[topic] = True
                        s["image"] = (stamp(m), ros_io.image_from_msg(m).copy())
                elif topic == bow.CLOTH_POINTS.name:
                    for s in slots:
                        s[topic] = True
                        s["points"] = (stamp(m), {k: v.copy() for k, v in ros_io.point_cloud_from_msg(m).items()})
            except (ros_io.RejectedInput, ValueError, IndexError):
                skipped += 1  # an invalid message (an injected fault): not the robot's or the person's state
    for t in sorted(desired_pose):
        if t in desired_w:
            arrival, p, q = desired_pose[t]
            tr.desired.add(t, arrival, p, q, desired_w[t])
    return tr, keyframes, first_person


def _stats(x: np.ndarray) -> dict:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"mean": None, "max": None, "rms": None, "n": 0}
    return {"mean": float(np.mean(x)), "max": float(np.max(x)), "rms": float(np.sqrt(np.mean(x ** 2))),
            "n": int(x.size)}


def _interp_rows(t_query: np.ndarray, t: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``rows`` (n, k) sampled at ``t`` onto ``t_query``."""
    return np.column_stack([np.interp(t_query, t, rows[:, j]) for j in range(rows.shape[1])])


def compute(trace: RunTrace, table, kinematics, limits, phases: list[tuple[str, float, float]],
            start_delay: float) -> dict:
    """All metrics; ``phases`` are (name, start, end) in sim time; ``limits`` has ``lower``/``upper`` (14,)."""

    a = trace.arrays()
    out: dict = {}

    # --- strain and its optimum for the true human configuration ---------------------------------
    s, g = a["strain"], a["gt_hands"]
    v_opt = np.full(len(s), np.nan)
    if len(g):
        gi = _interp_rows(s[:, 0], g[:, 0], g[:, 1:]) if len(s) else np.zeros((0, 6))
        for k, row in enumerate(gi):
            try:
                human = task_frame(row[:3], row[3:])
            except ValueError:
                continue
            _, alpha = level_frame(human)
            v_opt[k] = table.optimum_V(human.w, alpha)
    ratio = s[:, 1] / v_opt if len(s) else np.zeros(0)
    series = {"t": s[:, 0] if len(s) else np.zeros(0), "V": s[:, 1] if len(s) else np.zeros(0),
              "V_opt": v_opt, "ratio": ratio, "max_stretch": s[:, 2] if len(s) else np.zeros(0)}

    # --- tracking: the robot's task frame at every joint state ------------------------------------
    j, o = a["joints"], a["odom"]
    n = min(len(j), len(o))
    j, o = j[:n], o[:n]
    # pos err, ori err, width err vs the GT-derived psi_R^d; the same vs the received one; and the received one's
    # own error (pos, ori) vs the GT-derived one: what perception and lookup, not control, added
    track = np.full((n, 8), np.nan)
    base_arm = np.zeros((n, 2))
    grippers = np.full((n, 6), np.nan)
    wanted = np.full((n, 4), np.nan)  # the grippers the task asks for (ground truth), x and y in odom
    d = a["desired"]
    gt_at_j = _interp_rows(j[:, 0], g[:, 0], g[:, 1:]) if len(g) and n else np.zeros((n, 6))
    for k in range(n):
        q, qd = j[k, 1:15], j[k, 15:29]
        base = tuple(o[k, 1:4])
        (R_l, p_l, J_l), (R_r, p_r, J_r) = kinematics.grippers(q, base)
        grippers[k] = np.concatenate([p_l, p_r])
        current = task_frame(p_l, p_r)
        u_base = o[k, 4:6]
        for J in (J_l, J_r):
            base_arm[k, 0] += float(np.linalg.norm(J[3:, 14:] @ u_base))
            base_arm[k, 1] += float(np.linalg.norm(J[3:, :14] @ qd))
        want = None
        if len(g) and j[k, 0] >= g[0, 0]:
            try:
                human = task_frame(gt_at_j[k, :3], gt_at_j[k, 3:])
                want, _ = desired_robot_frame(human, table)
                (wl, wr) = want.hands()
                wanted[k] = wl[0], wl[1], wr[0], wr[1]
                track[k, :3] = (np.linalg.norm(current.p - want.p), quat_angle(current.quat_wxyz, want.quat_wxyz),
                                abs(current.w - want.w))
            except ValueError:
                pass
        if len(d):
            i = int(np.searchsorted(d[:, 1], j[k, 0], side="right")) - 1  # the newest received by then
            if i >= 0:
                got = TaskFrame(d[i, 2:5], d[i, 5:9], d[i, 9])
                track[k, 3:6] = (np.linalg.norm(current.p - got.p), quat_angle(current.quat_wxyz, got.quat_wxyz),
                                 abs(current.w - got.w))
                if want is not None:
                    track[k, 6:] = (np.linalg.norm(got.p - want.p), quat_angle(got.quat_wxyz, want.quat_wxyz))
    series.update(t_robot=j[:, 0] if n else np.zeros(0), tracking=track, grippers=grippers, base=o[:, 1:4],
                  base_arm=base_arm)
    alone = base_alone(j[:, 0], wanted, o[:, 1:4]) if n else np.zeros((0, 2))

    margin = (np.minimum(j[:, 1:15] - limits.lower, limits.upper - j[:, 1:15]) if n else np.zeros((0, 14)))
    out["joint_limit_margin_min_rad"] = float(np.min(margin)) if n else None
    if n:
        worst = np.unravel_index(np.argmin(margin), margin.shape)
        out["joint_limit_margin_min_at"] = {"t_s": float(j[worst[0], 0]), "joint": int(worst[1])}

    out["joint_limit_contacts"] = joint_limit_contacts(j[:, 0], margin) if n else []
    out.update(closest_to_person(a["odom"], a["gt_person"]))
    out.update(arms_closest_to_person(a["joints"], a["odom"], a["gt_person"], kinematics))
    out["initial_transient"] = initial_transient(series["t"], series["V"], start_delay)
    out["initial_transient"]["arms_first_move_s"] = first_arm_motion(j[:, 0], j[:, 15:29]) if n else None

    # --- perception error ----------------------------------------------------------------------------
    h = a["hands"]
    hand_err = np.full(len(h), np.nan)
    if len(h) and len(g):
        gh = _interp_rows(h[:, 0], g[:, 0], g[:, 1:])
        ok = (h[:, 0] >= g[0, 0]) & (h[:, 0] <= g[-1, 0])
        e = np.concatenate([np.linalg.norm(h[:, 1:4] - gh[:, :3], axis=1),
                            np.linalg.norm(h[:, 4:7] - gh[:, 3:], axis=1)])
        hand_err = np.where(np.concatenate([ok, ok]), e, np.nan)
    out["hand_error_m_rms"] = _stats(hand_err)["rms"]
    out["hand_error_m_max"] = _stats(hand_err)["max"]

    # --- latency: camera image -> desired frame arrival -> first base command after it --------------
    lat_frame = d[:, 1] - d[:, 0] if len(d) else np.zeros(0)
    cmd = a["cmd_vel"]
    lat_cmd = []
    tw = a["twist_arrivals"][:, 0] if len(a["twist_arrivals"]) else np.zeros(0)
    if len(d) and len(cmd) and len(tw):
        for ts, ta in d[:, :2]:
            # strictly later: a twist the recorder files at the frame's own (coarse) sim time came before it
            i = np.searchsorted(tw, ta, side="right")
            if i >= len(tw):
                continue
            k = np.searchsorted(cmd[:, 0], tw[i], side="left")
            if k < len(cmd):
                lat_cmd.append(cmd[k, 0] - ts)
    out["latency_s"] = {
        "image_to_desired_frame_median": _median(lat_frame), "image_to_desired_frame_p95": _pct(lat_frame, 95),
        "image_to_base_command_median": _median(np.array(lat_cmd)),
        "image_to_base_command_p95": _pct(np.array(lat_cmd), 95)}

    # --- whole run and per phase ----------------------------------------------------------------------
    def window(t0: float, t1: float) -> dict:
        ms = (series["t"] >= t0) & (series["t"] < t1)
        mr = (series["t_robot"] >= t0) & (series["t_robot"] < t1)
        ba = base_arm[mr].sum(axis=0)
        V, r = series["V"][ms], ratio[ms]
        return {
            "strain": {"mean": _f(np.mean(V)) if V.size else None, "max": _f(np.max(V)) if V.size else None,
                       "optimum_mean": _f(np.nanmean(v_opt[ms])) if np.any(np.isfinite(v_opt[ms])) else None,
                       "ratio_to_optimum_mean": _f(np.nanmean(r)) if np.any(np.isfinite(r)) else None,
                       "ratio_to_optimum_max": _f(np.nanmax(r)) if np.any(np.isfinite(r)) else None,
                       "max_stretch": _f(np.max(series["max_stretch"][ms])) if V.size else None},
            "tracking_error": _tracking(track[mr]),
            "base_share_of_gripper_motion": _f(ba[0] / ba.sum()) if ba.sum() > 1e-9 else None,
            "base_arm_motion_by_second": (motion_by_second(series["t_robot"][mr], base_arm[mr], t0)
                                          if math.isfinite(t0) else None),
            # the path's demand on the arms, given where the base is: the wanted grippers' planar motion the base
            # could not have given by itself
            "base_alone_shortfall": _shortfall(alone[mr]),
            "base_reversals": base_reversals(o[mr, 4]),
            "base_speed_max": ({"v_m_s": _f(np.max(np.abs(o[mr, 4]))), "omega_rad_s": _f(np.max(np.abs(o[mr, 5])))}
                               if np.any(mr) else None),
            "arms_from_path_start_rad": arms_from_path_start(j[:, 0], j[:, 1:15], start_delay, t0, t1),
            "base_course": base_course(a["odom"], a["gt_person"], t0, t1),
        }

    t_end = max(series["t"][-1] if len(series["t"]) else 0.0, series["t_robot"][-1] if n else 0.0)
    whole = window(-math.inf, math.inf)
    out["strain"] = whole["strain"]
    out["strain_after_start"] = window(start_delay, math.inf)["strain"]
    out["tracking_error"] = whole["tracking_error"]
    out["base_share_of_gripper_motion"] = whole["base_share_of_gripper_motion"]
    out["phases"] = [dict(name=name, start_s=t0, end_s=min(t1, t_end), **window(t0, t1))
                     for name, t0, t1 in phases if t0 < t_end]
    return out, series


# a joint meets its limit when it is held at the QP's barrier: the shipped joint_margin (0.05 rad) plus this much
CONTACT_SLACK = 0.01  # [rad]
JOINT_MARGIN = 0.05  # [rad] config/wholebody_qp.yaml's joint_margin, the same in both controller profiles
CONTACT_GAP = 0.1  # [s] contacts this close together are one
# the base drives forward or backward when |v| is above this; a change of that sign is a reversal (the zig-zag a
# unicycle makes to shift sideways in its no-slip direction)
REVERSAL_SPEED = 0.02  # [m/s]


def closest_to_person(odom: np.ndarray, person: np.ndarray) -> dict:
    """The least gap [m] between the base's footprint (``clearance.base_footprint``, the shipped URDF's) and the
    person's torso over the stamps both series cover, and when (sim s): ``person_clearance_min_m`` (negative: they
    overlap), ``person_clearance_min_at_s``; None without both series. ``odom`` (n, >= 4): t, x, y, theta;
    ``person`` (m, 4) the same of the person, interpolated to the odometry's stamps."""
    if not len(odom) or not len(person):
        return {"person_clearance_min_m": None, "person_clearance_min_at_s": None}
    ok = (odom[:, 0] >= person[0, 0]) & (odom[:, 0] <= person[-1, 0])
    if not np.any(ok):
        return {"person_clearance_min_m": None, "person_clearance_min_at_s": None}
    o = odom[ok]
    at = _interp_rows(o[:, 0], person[:, 0], person[:, 1:3])
    gap = person_clearance(o[:, 1:4], at, base_footprint(), TORSO_RADIUS)
    k = int(np.argmin(gap))
    return {"person_clearance_min_m": float(gap[k]), "person_clearance_min_at_s": float(o[k, 0])}


def arms_closest_to_person(joints: np.ndarray, odom: np.ndarray, person: np.ndarray, kinematics) -> dict:
    """The least plan-view gap [m] between the arms' skeletons (``clearance.arm_clearance``) and the person's torso
    over the joint states the other series cover, and when: ``person_arm_clearance_min_m`` (negative: an arm's
    axis passes through the torso), ``person_arm_clearance_min_at_s``. ``joints`` (n, >= 15): t, q (14);
    ``odom`` (m, >= 4): t, x, y, theta; ``person`` (p, 4) the same of the person; both interpolated to the joint
    states' stamps (theta unwrapped), so that a gap in one series does not shift the other."""
    none = {"person_arm_clearance_min_m": None, "person_arm_clearance_min_at_s": None}
    if not len(joints) or not len(person) or not len(odom):
        return none
    t = joints[:, 0]
    ok = (t >= max(person[0, 0], odom[0, 0])) & (t <= min(person[-1, 0], odom[-1, 0]))
    if not np.any(ok):
        return none
    base = _interp_rows(t[ok], odom[:, 0], np.column_stack([odom[:, 1:3], np.unwrap(odom[:, 3])]))
    at = _interp_rows(t[ok], person[:, 0], person[:, 1:3])
    gaps = [arm_clearance(kinematics.arm_skeletons_stacked(q, tuple(b))[0], c, TORSO_RADIUS)
            for q, b, c in zip(joints[ok, 1:15], base, at)]
    k = int(np.argmin(gaps))
    return {"person_arm_clearance_min_m": float(gaps[k]), "person_arm_clearance_min_at_s": float(t[ok][k])}


def arms_from_path_start(t: np.ndarray, q: np.ndarray, path_start: float, t0: float, t1: float) -> list | None:
    """How far the arms' joints ``q`` (n, 14) [rad] at stamps ``t`` (n,) [s] are from the first ones at or after
    ``path_start`` (2-norm), at the first and last stamp in [t0, t1): whether they come back towards where they
    started the path (relax) or go on from it; None without joint states there."""
    t, q = np.asarray(t, dtype=float), np.asarray(q, dtype=float)
    m = (t >= t0) & (t < t1)
    if not len(t) or not np.any(m):
        return None
    ref = q[min(int(np.searchsorted(t, path_start)), len(t) - 1)]
    inside = q[m]
    return [_f(np.linalg.norm(inside[0] - ref)), _f(np.linalg.norm(inside[-1] - ref))]


# a displacement shorter than this has no direction worth stating
TRAVEL_MIN = 0.05  # [m]


def travel_deg(d: np.ndarray) -> float | None:
    """[deg] the direction of the planar displacement ``d`` (2,) [m], None below TRAVEL_MIN."""
    return round(math.degrees(math.atan2(d[1], d[0])), 1) if np.hypot(*d) >= TRAVEL_MIN else None


def base_course(odom: np.ndarray, person: np.ndarray, t0: float, t1: float) -> dict | None:
    """How the base went over [t0, t1) against the person: its heading at the first and last odometry sample there
    [deg], and the directions the base and the person travelled between those times [deg] (None when short of
    TRAVEL_MIN, or with no person). ``odom`` rows (t, x, y, theta, ...), ``person`` rows (t, x, y, ...). A base
    that must follow the person without sliding is in line when it heads along the person's travel (forward) or
    against it (backing up): then the arms need not take a sideways part. None without odometry there."""
    o = odom[(odom[:, 0] >= t0) & (odom[:, 0] < t1)] if len(odom) else odom
    if len(o) < 2:
        return None
    a, b = o[0], o[-1]
    person_travel = None
    if len(person) >= 2 and person[0, 0] <= a[0] and person[-1, 0] >= b[0]:
        ends = _interp_rows(np.array([a[0], b[0]]), person[:, 0], person[:, 1:3])
        person_travel = travel_deg(ends[1] - ends[0])
    def heading(theta: float) -> float:  # within +-180: a dead-reckoned theta need not be wrapped
        return round(math.degrees(math.atan2(math.sin(theta), math.cos(theta))), 1)
    return {"heading_deg": [heading(a[3]), heading(b[3])],
            "travel_deg": travel_deg(b[1:3] - a[1:3]), "person_travel_deg": person_travel}


def joint_limit_contacts(t: np.ndarray, margin: np.ndarray) -> list[dict]:
    """Each arm joint's spells at its limit: ``t`` (n,) [s], ``margin`` (n, 14) [rad] from the nearer limit ->
    [{"joint": name, "from_s", "to_s", "min_margin_rad"}], in time order."""
    out = []
    for i, name in enumerate(bow.ARM_JOINTS):
        idx = np.flatnonzero(margin[:, i] <= JOINT_MARGIN + CONTACT_SLACK)
        if not len(idx):
            continue
        breaks = np.flatnonzero(np.diff(t[idx]) >= CONTACT_GAP)
        for first, last in zip(idx[np.r_[0, breaks + 1]], idx[np.r_[breaks, len(idx) - 1]]):
            out.append({"joint": name, "from_s": float(t[first]), "to_s": float(t[last]),
                        "min_margin_rad": float(np.min(margin[first:last + 1, i]))})
    return sorted(out, key=lambda c: c["from_s"])


def initial_transient(t: np.ndarray, V: np.ndarray, start_delay: float) -> dict:
    """The strain's start transient, before the person walks (``t`` < ``start_delay``): its peak V [m^2] and when
    [s], the value it settles to (V's mean over the settle phase's last FINAL_WINDOW), and the time [s] from the
    peak until V stays within SETTLED of that value (None: still outside at the settle phase's end)."""
    m = (t < start_delay) & np.isfinite(V)
    if not np.any(m):
        return {"peak_V": None, "peak_at_s": None, "settled_V": None, "settling_time_s": None}
    ts, Vs = t[m], V[m]
    k = int(np.argmax(Vs))
    settled = float(np.mean(Vs[ts >= ts[-1] - FINAL_WINDOW]))
    return {"peak_V": float(Vs[k]), "peak_at_s": float(ts[k]), "settled_V": settled,
            "settling_time_s": settling_time(ts, Vs, settled)}


# [rad/s] an arm joint faster than this moves: the fake BOW's joint states at rest are exactly 0, a real arm's are
# not; a first command towards the pose moves the arms far faster (~0.5 rad/s)
ARM_MOVING = 0.01


def first_arm_motion(t: np.ndarray, qd: np.ndarray) -> float | None:
    """[s] the first joint state ``t`` (n,) at which an arm joint's velocity ``qd`` (n, 14) [rad/s] exceeds
    ARM_MOVING (None: never): when the controllers first moved the grippers from their start."""
    moving = np.flatnonzero(np.max(np.abs(qd), axis=1) > ARM_MOVING) if len(t) else []
    return float(t[moving[0]]) if len(moving) else None


def base_fit(base: np.ndarray, points: np.ndarray, velocities: np.ndarray) -> tuple[np.ndarray, float]:
    """The unicycle input u = (v [m/s], omega [rad/s]) that best moves two points rigidly with the base, and what
    is left: least squares over both points' planar velocities.

    ``base`` (3,): x, y [m], theta [rad] in odom; ``points`` (2, 2) and ``velocities`` (2, 2): each point's x, y [m]
    and its wanted xdot, ydot [m/s]. Returns (u (2,), |residual| [m/s] over the four components)."""
    c, s = math.cos(base[2]), math.sin(base[2])
    d = points - base[:2]
    A = np.array([[c, -d[0, 1]], [s, d[0, 0]], [c, -d[1, 1]], [s, d[1, 0]]])
    b = velocities.reshape(4)
    u = np.linalg.lstsq(A, b, rcond=None)[0]
    return u, float(np.linalg.norm(A @ u - b))


def base_alone(t: np.ndarray, points: np.ndarray, base: np.ndarray, lag: float = 0.1) -> np.ndarray:
    """How much of two wanted points' planar motion the base alone cannot give, per sample: (n, 2) columns
    |residual| and |wanted velocity| [m/s] (:func:`base_fit`), NaN where undefined.

    ``t`` (n,) [s]; ``points`` (n, 4): the points' x, y, x, y [m] in odom (the grippers the task asks for);
    ``base`` (n, 3): the base's pose then. Velocities are forward differences over ``lag`` s (finer ones are
    the ground truth's own jitter)."""
    out = np.full((len(t), 2), np.nan)
    ahead = np.searchsorted(t, t + lag)
    for k in range(len(t)):
        k2 = ahead[k]
        if k2 >= len(t) or not (np.all(np.isfinite(points[k])) and np.all(np.isfinite(points[k2]))):
            continue
        wanted = ((points[k2] - points[k]) / (t[k2] - t[k])).reshape(2, 2)
        _, residual = base_fit(base[k], points[k].reshape(2, 2), wanted)
        out[k] = residual, np.linalg.norm(wanted)
    return out


def base_reversals(v: np.ndarray) -> int:
    """How often the base's forward speed ``v`` (n,) [m/s] changes sign, counting only |v| > REVERSAL_SPEED."""
    moving = v[np.abs(v) > REVERSAL_SPEED]
    return int(np.count_nonzero(np.diff(np.sign(moving)))) if len(moving) > 1 else 0


def motion_by_second(t: np.ndarray, base_arm: np.ndarray, t0: float) -> list[list[float]]:
    """The grippers' motion from the base and from the arms, summed per 1-s slice from ``t0`` [s]: ``t`` (n,) the
    robot state's times, ``base_arm`` (n, 2) each sample's |gripper velocity| from the base and from the arms
    [m/s, both grippers summed]. Rows [base, arm] (their ratio is the slice's base share)."""
    if not len(t):
        return []
    slot = np.floor(t - t0).astype(int)
    n = int(slot.max()) + 1 if slot.max() >= 0 else 0
    sums = np.zeros((n, 2))
    np.add.at(sums, slot[slot >= 0], base_arm[slot >= 0])
    return [[_f(b), _f(a)] for b, a in sums]


def _shortfall(alone: np.ndarray) -> float | None:
    """Summed |residual| over summed |wanted velocity| of :func:`base_alone` rows; None when nothing moved."""
    ok = np.all(np.isfinite(alone), axis=1)
    wanted = alone[ok, 1].sum()
    return _f(alone[ok, 0].sum() / wanted) if wanted > 1e-6 else None


def _tracking(track: np.ndarray) -> dict:
    names = ("position_m", "orientation_rad", "width_m")
    out = {}
    for k, name in enumerate(names):
        st = _stats(track[:, k]) if len(track) else _stats(np.zeros(0))
        sr = _stats(track[:, 3 + k]) if len(track) else _stats(np.zeros(0))
        out[name] = {"mean": st["mean"], "max": st["max"], "rms": st["rms"]}
        out[f"{name}_vs_received"] = {"mean": sr["mean"], "max": sr["max"], "rms": sr["rms"]}
    for k, name in enumerate(("received_frame_position_m", "received_frame_orientation_rad")):
        st = _stats(track[:, 6 + k]) if len(track) else _stats(np.zeros(0))
        out[name] = {"mean": st["mean"], "max": st["max"], "rms": st["rms"]}
    return out


def _f(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _median(x: np.ndarray):
    return float(np.median(x)) if x.size else None


def _pct(x: np.ndarray, q: float):
    return float(np.percentile(x, q)) if x.size else None
