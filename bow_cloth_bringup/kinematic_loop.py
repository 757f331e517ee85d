"""The controllers alone on the kinematic model: a person turning in place, or walking one of the fake BOW's paths,
closed in seconds of arithmetic (pure).

What runs is the arithmetic of the two controller nodes, built from their shipped parameters (``config/``, either
profile, with overrides) by the nodes' own functions: the desired frame from the pose table for the person's true
hands on the fake BOW's camera grid (``camera_rate``), its feed-forward (``TargetPredictor``) and the plan
(``PredictiveLayer``, dropped while the output holds, re-planned after the tick), the task law (eqs. 5-7) with the
node's rejection, give-up rule and speed clamp, and the whole-body QP (eqs. 8-11, line of sight included)
following the plan while it is fresh, its command clipped as the node clips it (a failed solve commands zero).
The loop closes on the commands themselves at the controllers' ``control_rate``: arm joints integrated within
their limits, the base an exact unicycle. The robot and the person start where a run on the fake BOW starts them
(the flat sheet's edge between the grippers of the carry posture and the person's hands), the robot moves into
the table's pose while the person stands, then the person turns on the spot (:class:`TurningPerson`) or walks a
path as the fake BOW walks it (:class:`WalkingPerson`).

Left out: the sheet, the camera and hand extraction, every latency (the desired frame is exact when it comes), the
robot's dynamics (the head is at its commanded pan at once), the sight rows' timeout and distance checks (the true
hands are always known), and ROS. So where a run on the fake BOW with ground-truth hands stops, this loop tells
whether the control alone stops there too (``bow-cloth kinematic``). Nothing here stops the base at the person
either: the gap between the base and the person's torso (``clearance``) is measured, and a run that closes it has
not completed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from bow_cloth_bringup.clearance import arm_clearance, base_footprint, person_clearance
from bow_cloth_bringup.metrics import arms_from_path_start, travel_deg
from bow_cloth_bringup.run_config import RunConfig
from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_control.interface import ARM_JOINTS
from bow_cloth_control.predictive import in_base, planar, rollout
from bow_cloth_control.resources import pose_table_path
from bow_cloth_control.task_controller import GiveUpRule, TargetPredictor, TaskController
from bow_cloth_control.task_controller_node import clamp_norm, predictive_layer, task_gains
from bow_cloth_control.task_frame import task_frame
from bow_cloth_control.wholebody_qp import QpError
from bow_cloth_control.wholebody_qp_node import build_controller
from bow_cloth_planner.table import PoseTable, desired_robot_frame
from bow_sim_bridge.cloth import ClothSpec
from bow_sim_bridge.fake_bow_node import CARRY_ARMS
from bow_sim_bridge.person import TORSO_RADIUS, Hands, PersonPath, hand_positions, load_path
from bow_sim_bridge.scene import SceneSpec
from bow_sim_bridge.unicycle import Pose2D

LIMIT_BAND = 0.01  # [rad] a joint this close to the QP's joint margin counts as at its limit
SETTLE = RunConfig().start_delay  # [s] the person stands this long first, as in a run: the robot moves into the pose


@dataclass(frozen=True)
class TurningPerson:
    """A person turning on the spot at ``rate`` [rad/s] through ``angle`` [rad] after standing ``settle`` [s]."""

    rate: float
    angle: float = math.pi
    settle: float = SETTLE

    def __post_init__(self):
        if not (math.isfinite(self.rate) and self.rate > 0 and math.isfinite(self.angle) and self.angle > 0
                and self.settle >= 0):
            raise ValueError(f"a turn needs a finite positive rate and angle and a settle >= 0: {self}")

    @property
    def duration(self) -> float:
        """[s] standing, then turning."""
        return self.settle + self.angle / self.rate

    def turned(self, t: float) -> float:
        """[rad] how far the person has turned at time t [s]."""
        return min(max(t - self.settle, 0.0), self.angle / self.rate) * self.rate

    def body(self, t: float, start: Pose2D) -> Pose2D:
        """The person's body pose at t [s]: ``start`` turned on the spot."""
        return Pose2D(start.x, start.y, start.theta + self.turned(t))

    def phases(self) -> list[tuple[str, float, float]]:
        """(phase, start, end) [s]: the turn."""
        return [("turn", self.settle, self.duration)]


@dataclass(frozen=True)
class WalkingPerson:
    """A person walking ``path`` after standing ``settle`` [s], as the fake BOW's scene walks it (path time is
    ``t - settle``)."""

    path: PersonPath
    settle: float = SETTLE

    @classmethod
    def named(cls, name_or_file: str) -> "WalkingPerson":
        """The shipped path ``name_or_file`` (or a YAML file), walked after the run's settle."""
        return cls(load_path(name_or_file))

    def __post_init__(self):
        if not (self.path.segments and math.isfinite(self.settle) and self.settle >= 0):
            raise ValueError(f"a walk needs a path with segments and a settle >= 0: {self.path.name}, {self.settle}")

    @property
    def duration(self) -> float:
        """[s] standing, then walking."""
        return self.settle + self.path.duration

    def turned(self, t: float) -> float:
        """[rad] how far the person has turned at time t [s] (the segments' turns summed, not wrapped)."""
        tp = t - self.settle
        return sum(s.turn * min(max(tp - s.start, 0.0), s.end - s.start) for s in self.path.segments)

    def body(self, t: float, start: Pose2D) -> Pose2D:
        """The person's body pose at t [s], walked from ``start``."""
        return self.path.pose_at(t - self.settle, start) if t > self.settle else start

    def phases(self) -> list[tuple[str, float, float]]:
        """(phase, start, end) [s] of each segment of the path, on the loop's clock."""
        return [(s.phase, self.settle + s.start, self.settle + s.end) for s in self.path.segments]


@dataclass(frozen=True)
class Layout:
    """Where a run on the fake BOW starts the person (body pose, odom) and how they hold their hands."""

    person: Pose2D
    hands: Hands


def start_layout(q: np.ndarray, kin) -> Layout:
    """The fake BOW's start (``bow_sim_bridge.scene.initial_layout``) for the robot at the origin in posture ``q``:
    the shipped sheet flat from the grippers' midpoint, the person's hands at its far edge, their body
    ``hand_forward`` beyond, facing the robot."""
    (_, p_l, _), (_, p_r, _) = kin.grippers(q, (0.0, 0.0, 0.0))
    cloth, scene = ClothSpec(held_edge=shipped_parameters("fake_bow")["held_edge"]), SceneSpec()
    origin = 0.5 * (p_l + p_r)
    person = Pose2D(float(origin[0]) + cloth.span + scene.hand_forward, float(origin[1]), math.pi)
    return Layout(person, Hands(scene.hand_forward, float(origin[2]), cloth.edge_held))


@dataclass(frozen=True)
class LoopResult:
    """One closed loop. ``completed``: the give-up rule never stopped the robot and neither its base nor its arms'
    axes overlapped the person's torso (``clearance``). ``stopped_at``: when the rule stopped it [s] (with the rule
    off, the paper's profile, the loop runs on and this is when it would have); ``turned_deg``: how far the person
    had turned by then (or at the end); the largest task-frame errors [m], [deg] from the turn's start and the
    least gaps [m] of the base and of the arms to the person's torso (negative: overlapping) over the whole loop;
    ``samples``: once a second the errors, the base's yaw [deg] and the joints at their limits; ``phases``: per phase
    of the person's motion, how the base and the grippers moved (:func:`phase_motion`); ``first_at_limit``:
    joint -> first time [s] within ``LIMIT_BAND`` of the QP's joint margin; ``predict``, ``give_up``: whether the
    plan ran and whether the rule stops the robot."""

    completed: bool
    stopped_at: float | None
    turned_deg: float
    position_error_max: float
    orientation_error_max_deg: float
    person_clearance_min: float
    person_arm_clearance_min: float
    predict: bool
    give_up: bool
    samples: list = field(default_factory=list)
    phases: list = field(default_factory=list)
    first_at_limit: dict = field(default_factory=dict)
    qp_relaxed: int = 0
    qp_failures: int = 0
    plans: int = 0

    def summary(self) -> dict:
        return {"completed": self.completed, "stopped_at_s": self.stopped_at,
                "turned_deg": round(self.turned_deg, 1),
                "position_error_max_m": round(self.position_error_max, 4),
                "orientation_error_max_deg": round(self.orientation_error_max_deg, 1),
                "person_clearance_min_m": round(self.person_clearance_min, 3),
                "person_arm_clearance_min_m": round(self.person_arm_clearance_min, 3), "predict": self.predict,
                "give_up": self.give_up,
                "first_at_limit_s": {k: round(v, 2) for k, v in self.first_at_limit.items()}, "phases": self.phases,
                "qp_relaxed": self.qp_relaxed, "qp_failures": self.qp_failures, "plans": self.plans}


def parameters(profile: str = "ours", overrides: dict | None = None) -> tuple[SimpleNamespace, SimpleNamespace]:
    """(task controller, whole-body QP) parameters of ``profile`` with ``overrides`` (node -> {name: value})."""
    overrides = overrides or {}
    unknown = set(overrides) - {"task_controller", "wholebody_qp"}
    if unknown:
        raise ValueError(f"overrides for nodes the loop does not run: {sorted(unknown)}")
    out = []
    for node in ("task_controller", "wholebody_qp"):
        values = shipped_parameters(node, profile)
        bad = set(overrides.get(node, {})) - set(values)
        if bad:
            raise ValueError(f"{node} has no parameters {sorted(bad)}")
        out.append(SimpleNamespace(**{**values, **overrides.get(node, {})}))
    return out[0], out[1]


def run_loop(person: TurningPerson | WalkingPerson, profile: str = "ours", predict: bool | None = None,
             tail: float = 1.0, overrides: dict | None = None) -> LoopResult:
    """The closed loop from the fake BOW's start through the person's turn or walk and ``tail`` [s] after it (at
    least the give-up time, so that an error at the end is judged), until the give-up rule stops the robot.
    ``predict`` overrides the profile's; ``overrides``: node -> {parameter: value} on top of the profile's files."""
    tp, qp = parameters(profile, overrides)
    if predict is not None:
        tp.predict = bool(predict)
    if not tail >= tp.give_up_time:
        raise ValueError(f"tail {tail} s is shorter than the give-up time {tp.give_up_time} s")
    c = build_controller(qp)
    c.task = TaskController(task_gains(tp))
    layer = predictive_layer(tp) if tp.predict else None
    table = PoseTable.load(pose_table_path())
    q, base = np.array(CARRY_ARMS, dtype=float), np.zeros(3)
    layout = start_layout(q, c.kin)
    c.capture(q, tuple(base))
    predictor = TargetPredictor(tp.feed_forward_window, tp.target_timeout)
    rule = GiveUpRule(tp.give_up_position_error, tp.give_up_orientation_error, tp.give_up_time)
    footprint = base_footprint()
    lo = c.kin.lower + c.limits.joint_margin + LIMIT_BAND
    hi = c.kin.upper - c.limits.joint_margin - LIMIT_BAND
    u_lim = np.concatenate([c.kin.velocity, [c.limits.base_linear, c.limits.base_angular]])
    dt, camera_period = 1.0 / tp.control_rate, 1.0 / shipped_parameters("fake_bow")["camera_rate"]
    samples, first, e_max, a_max, gap, arm_gap, stopped = [], {}, 0.0, 0.0, math.inf, math.inf, None
    motion = []  # per tick: t, the base (x, y, yaw), the person (x, y), the grippers' sideways speed by source, q
    desired, t_frame, plan, t_plan, t_rejected = None, 0.0, None, -math.inf, -math.inf
    for k in range(int(round((person.duration + tail) / dt)) + 1):
        t = k * dt
        b = tuple(base)
        body = person.body(t, layout.person)
        if t >= t_frame - 1e-9:  # a new desired frame, from the person's true hands, on the camera's grid
            t_frame += camera_period
            desired, _ = desired_robot_frame(task_frame(*hand_positions(body, layout.hands)), table)
            predictor.add(t, desired)
            if layer is not None:
                layer.add(t, desired)
        target, feed_forward = desired, None
        if tp.feed_forward and (predicted := predictor.predict(t)) is not None:
            target, feed_forward = predicted
        grippers, cmd = c.tick_task(q, b, target, feed_forward)
        if t >= person.settle:  # the turn's errors, not the move into the table's pose
            e_max, a_max = max(e_max, cmd.position_error), max(a_max, cmd.orientation_error)
        held = False
        if cmd.position_error > tp.max_target_distance:  # the node rejects such a frame and holds
            t_rejected = t
        if t < t_rejected + tp.reject_hold:
            held = True
        elif tp.give_up:
            held = rule.update(t, cmd.position_error, cmd.orientation_error)
        else:  # the paper's profile: the rule only watches
            rule.update(t, cmd.position_error, cmd.orientation_error)
        if stopped is None and rule.reason:
            stopped = round(t, 2)
        if held and tp.give_up and rule.reason:
            break
        if held and layer is not None:  # as the node: a plan made before a hold assumes a motion that did not happen
            layer.drop("holding")
        elif layer is not None and (u_plan := layer.base_command(t)) is not None:
            plan, t_plan = u_plan, t
        fresh_plan = plan if t - t_plan <= qp.input_timeout else None  # the QP node's freshness rule
        u = np.zeros(16)
        if not held:
            cmd = _clamped(cmd, tp.max_linear_speed, tp.max_angular_speed)
            hands = np.array(hand_positions(body, layout.hands))
            pan = c.head_pan_towards(b, hands.mean(axis=0)) if qp.head_tracking else 0.0
            sight = c.sight(q, b, hands, pan) if max(qp.sight_clearance, qp.person_keep_out, qp.person_clearance) > 0 \
                else None
            try:
                u = np.clip(c.tick_qp(q, b, grippers, cmd, sight, fresh_plan, qp.weight_base_plan).u, -u_lim, u_lim)
            except QpError:
                u = np.zeros(16)  # as the node: a failed solve commands zero
        if layer is not None and not held and layer.due(t):  # as the node: re-plan after the tick's outputs
            frame = task_frame(grippers[0][1], grippers[1][1])
            layer.update(t, base, in_base(base, planar(frame.p, frame.R)))
        motion.append((t, *b, body.x, body.y, *sideways_by_source(grippers, b, u), *q))
        at_limit = np.flatnonzero((q <= lo) | (q >= hi))
        for i in at_limit:
            first.setdefault(ARM_JOINTS[i], t)
        centre = np.array([body.x, body.y])
        gap = min(gap, float(person_clearance(base, centre, footprint, TORSO_RADIUS)[0]))
        arm_gap = min(arm_gap, arm_clearance(c.kin.arm_skeletons_stacked(q, b)[0], centre, TORSO_RADIUS))
        if k % 100 == 0:
            samples.append({"t": round(t, 2), "position_error_m": round(cmd.position_error, 4),
                            "orientation_error_deg": round(math.degrees(cmd.orientation_error), 2),
                            "base_yaw_deg": round(math.degrees(base[2]), 2),
                            "at_limit": [ARM_JOINTS[i] for i in at_limit]})
        q = np.clip(q + u[:14] * dt, c.kin.lower, c.kin.upper)
        base = rollout(base, u[None, 14:], dt)[1]
    end = stopped if stopped is not None else person.duration + tail
    return LoopResult(stopped is None and gap >= 0.0 and arm_gap >= 0.0, stopped, math.degrees(person.turned(end)),
                      e_max, math.degrees(a_max), gap, arm_gap, layer is not None, bool(tp.give_up), samples,
                      phase_motion(np.array(motion), person.phases(), person.settle), first,
                      c.solver.relaxations, c.solver.failures, 0 if layer is None else layer.counts["plans"])


def sideways_by_source(grippers, base: tuple, u: np.ndarray) -> tuple[float, float]:
    """The grippers' midpoint's speed [m/s] along the base's left axis under the command ``u`` (16,), split into
    what the base's rotation gives (the grippers sit ahead of the wheels, so turning the chair swings them
    sideways) and what the arms' joints give; the base's forward speed gives none. ``grippers``: per gripper
    (R, p, J (6, 16)), J rows [omega; v] in odom."""
    J = 0.5 * (grippers[0][2][3:6] + grippers[1][2][3:6])  # (3, 16) the midpoint's linear velocity
    left = np.array([-math.sin(base[2]), math.cos(base[2]), 0.0])
    return float(left @ J[:, 15] * u[15]), float(left @ (J[:, :14] @ u[:14]))


def phase_motion(motion: np.ndarray, phases: list, path_start: float) -> list[dict]:
    """Per phase (name, start, end [s]) that the loop reached: the base's yaw at its start and end [deg], the
    directions [deg] in which the base and the person travelled over it (None below 5 cm), the mean sideways
    speeds of the grippers' midpoint from the base's rotation and from the arms [m/s] (:func:`sideways_by_source`),
    and how far the arms' joints are from where they were at ``path_start`` [s], at the phase's start and end
    (a run's ``arms_from_path_start_rad``: whether the arms relax). ``motion``: rows (t, base x, y, yaw, person
    x, y, sideways from rotation, from arms, the 14 arm joints)."""
    out = []
    for name, t0, t1 in phases:
        rows = motion[(motion[:, 0] >= t0 - 1e-9) & (motion[:, 0] <= t1 + 1e-9)]
        if len(rows) < 2:
            continue
        a, b = rows[0], rows[-1]
        out.append({"phase": name, "t_s": [round(float(a[0]), 2), round(float(b[0]), 2)],
                    "base_yaw_deg": [round(math.degrees(a[3]), 1), round(math.degrees(b[3]), 1)],
                    "base_travel_deg": travel_deg(b[1:3] - a[1:3]), "person_travel_deg": travel_deg(b[4:6] - a[4:6]),
                    "sideways_from_base_rotation_m_s": round(float(rows[:, 6].mean()), 4),
                    "sideways_from_arms_m_s": round(float(rows[:, 7].mean()), 4),
                    "arms_from_path_start_rad": _rounded(arms_from_path_start(motion[:, 0], motion[:, 8:22],
                                                                              path_start, t0, t1))})
    return out


def _rounded(span: list | None) -> list | None:
    return None if span is None else [round(float(x), 3) for x in span]


def _clamped(cmd, max_linear: float, max_angular: float):
    """The task command with each gripper's twist clamped as the task controller node publishes it."""
    return type(cmd)(clamp_norm(cmd.v_left, max_linear), clamp_norm(cmd.v_right, max_linear),
                     clamp_norm(cmd.omega_left, max_angular), clamp_norm(cmd.omega_right, max_angular),
                     cmd.task_velocity, cmd.position_error, cmd.orientation_error, cmd.width_error)
