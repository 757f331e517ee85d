"""The controllers alone on the kinematic model: a person turning in place, closed in ~1 s of arithmetic (pure).

What runs is the arithmetic of the two controller nodes with their shipped parameters (``config/``, either
profile): the desired frame's feed-forward (``TargetPredictor``) and the plan (``PredictiveLayer``) fed at the
camera's rate, the task law (eqs. 5-7), the whole-body QP (eqs. 8-11, line of sight included) following the plan,
and the give-up rule. The loop closes on the commands themselves: arm joints integrated within their limits, the
base as an exact unicycle. There is no sheet, no camera, no hand extraction, no latency and no ROS: the desired
frame is the exact one of a person turning in place (``docs/control.md``, "Rotating in place": the desired edge
``radius`` from the turning axis, facing it).

So where the run on the fake BOW stops, this loop tells whether the control alone stops there too, in a second
instead of minutes (``bow-cloth kinematic``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_control.controller import WholeBodyController
from bow_cloth_control.interface import ARM_JOINTS
from bow_cloth_control.predictive import PlannerSettings, PredictiveLayer, TwistModel, in_base, planar, rollout
from bow_cloth_control.quaternions import R2q
from bow_cloth_control.reach import read_reach, rot_z
from bow_cloth_control.resources import config_file
from bow_cloth_control.task_controller import TargetPredictor, TaskGains
from bow_cloth_control.task_frame import TaskFrame, task_frame
from bow_cloth_control.wholebody_qp import QpLimits, QpWeights
from bow_sim_bridge.fake_bow_node import CARRY_ARMS

DT = 0.01  # [s] the controllers' 100 Hz tick
CAMERA_EVERY = 7  # ticks between desired frames: the camera's ~15 Hz
LIMIT_BAND = 0.01  # [rad] a joint this close to the QP's margin counts as at its limit


@dataclass(frozen=True)
class TurningPerson:
    """A person turning on the spot at ``rate`` [rad/s] through ``angle`` [rad] after standing ``settle`` [s];
    the desired edge ``radius`` [m] from their axis, facing it, and their hands ``hands_ahead`` [m] beyond it."""

    rate: float
    angle: float = math.pi
    radius: float = 0.65
    settle: float = 1.0
    hands_ahead: float = 0.3

    def __post_init__(self):
        if not (self.rate > 0 and self.angle > 0 and self.radius > 0 and self.settle >= 0):
            raise ValueError(f"a turn needs a positive rate, angle and radius: {self}")

    @property
    def duration(self) -> float:
        """[s] standing, then turning."""
        return self.settle + self.angle / self.rate

    def turned(self, t: float) -> float:
        """[rad] how far the person has turned at time t [s]."""
        return min(max(t - self.settle, 0.0), self.angle / self.rate) * self.rate

    def desired(self, t: float, start: TaskFrame) -> TaskFrame:
        """The desired frame at t [s], ``start`` rotated about the vertical axis ``radius`` ahead of it."""
        yaw0 = planar(start.p, start.R)[2]
        axis = start.p[:2] + self.radius * np.array([math.cos(yaw0), math.sin(yaw0)])
        a = yaw0 + self.turned(t)
        p = np.array([axis[0] - self.radius * math.cos(a), axis[1] - self.radius * math.sin(a), start.p[2]])
        return TaskFrame(p, R2q(rot_z(a - yaw0) @ start.R), start.w)

    def hands(self, frame: TaskFrame) -> np.ndarray:
        """The person's hands (2, 3) [m] for a desired frame: ``hands_ahead`` beyond it along its x axis."""
        return np.array(frame.hands()) + self.hands_ahead * frame.R[:, 0]


@dataclass(frozen=True)
class LoopResult:
    """``stopped_at``: the time [s] the give-up rule stops the robot (None: the error stayed within its limits to
    the end); with the rule off (the paper's profile) the loop runs on, and ``stopped_at`` is when it would have
    stopped. ``turned_deg``: how far the person had turned by then; per second, ``samples`` of the task error
    (m, deg), the base's yaw (deg) and the joints at their limits; ``first_at_limit``: joint -> first time [s];
    the maxima of the errors [m], [deg] over the whole run."""

    completed: bool
    stopped_at: float | None
    turned_deg: float
    position_error_max: float
    orientation_error_max_deg: float
    samples: list = field(default_factory=list)
    first_at_limit: dict = field(default_factory=dict)
    qp_relaxed: int = 0
    plans: int = 0

    def summary(self) -> dict:
        return {"completed": self.completed, "stopped_at_s": self.stopped_at, "turned_deg": round(self.turned_deg, 1),
                "position_error_max_m": round(self.position_error_max, 4),
                "orientation_error_max_deg": round(self.orientation_error_max_deg, 1),
                "first_at_limit_s": {k: round(v, 2) for k, v in self.first_at_limit.items()},
                "qp_relaxed": self.qp_relaxed, "plans": self.plans}


def controllers(profile: str = "ours", predict: bool | None = None):
    """The shipped controllers of ``profile``: (WholeBodyController, PredictiveLayer or None, task parameters,
    QP parameters); ``predict`` overrides the profile's ``predict``."""
    tp, qp = shipped_parameters("task_controller", profile), shipped_parameters("wholebody_qp", profile)
    c = WholeBodyController(gains=TaskGains(tp["gain_orientation"], tp["gain_position"], tp["gain_width"],
                                            tp["gain_keep_orientation"]),
                            weights=QpWeights(qp["weight_internal"], qp["weight_base"], qp["weight_arm_effort"],
                                              qp["posture_gain"]))
    k = c.kin
    c.limits = QpLimits(k.lower, k.upper, k.velocity, qp["base_max_linear_velocity"], qp["base_max_angular_velocity"],
                        qp["joint_margin"], qp["barrier_gain"], qp["torso_clearance"],
                        gripper_clearance=qp["gripper_clearance"], sight_clearance=qp["sight_clearance"])
    layer = None
    if tp["predict"] if predict is None else predict:
        settings = PlannerSettings(steps=int(round(tp["predict_horizon"] / tp["predict_step"])),
                                   dt=tp["predict_step"], max_linear=tp["predict_max_linear"],
                                   max_angular=tp["predict_max_angular"], keep_out=tp["predict_keep_out"])
        layer = PredictiveLayer(read_reach(tp["reach_file"] or config_file("edge_reach.json")), settings,
                                tp["predict_rate"], TwistModel(tp["predict_window"],
                                                               max_residual=tp["predict_max_residual"]),
                                tp["predict_hands_ahead"])
    return c, layer, tp, qp


def run_loop(person: TurningPerson, profile: str = "ours", predict: bool | None = None,
             tail: float = 1.0) -> LoopResult:
    """The closed loop from the carry posture through the person's turn and ``tail`` [s] after it, until the
    give-up rule (the task controller's ``give_up_*`` parameters) would stop the robot."""
    c, layer, tp, qp = controllers(profile, predict)
    q, base = np.array(CARRY_ARMS, dtype=float), np.zeros(3)
    c.capture(q, tuple(base))
    start = task_frame(*[g[1] for g in c.kin.grippers(q, tuple(base))])
    predictor = TargetPredictor(tp["feed_forward_window"], tp["target_timeout"])
    lo, hi = c.kin.lower + c.limits.joint_margin + LIMIT_BAND, c.kin.upper - c.limits.joint_margin - LIMIT_BAND
    limits_e, limits_a = tp["give_up_position_error"], math.radians(tp["give_up_orientation_error"])
    plan_weight = qp["weight_base_plan"]
    over, samples, first, e_max, a_max, stopped = 0.0, [], {}, 0.0, 0.0, None
    desired = start
    steps = int(round((person.duration + tail) / DT))
    for k in range(steps + 1):
        t = k * DT
        b = tuple(base)
        if k % CAMERA_EVERY == 0:
            desired = person.desired(t, start)
            predictor.add(t, desired)
            if layer is not None:
                layer.add(t, desired)
        target, feed_forward = desired, None
        if tp["feed_forward"] and (predicted := predictor.predict(t)) is not None:
            target, feed_forward = predicted
        grippers, cmd = c.tick_task(q, b, target, feed_forward)
        hands = person.hands(desired)
        pan = c.head_pan_towards(b, hands.mean(axis=0)) if qp["head_tracking"] else 0.0
        sight = c.sight(q, b, hands, pan) if qp["sight_clearance"] > 0 else None
        plan = layer.base_command(t) if layer is not None else None
        u = c.tick_qp(q, b, grippers, cmd, sight, plan, plan_weight).u
        if layer is not None and layer.due(t):  # as the node: re-plan after the tick's outputs
            frame = task_frame(grippers[0][1], grippers[1][1])
            layer.update(t, base, in_base(base, planar(frame.p, frame.R)))
        q = np.clip(q + u[:14] * DT, c.kin.lower, c.kin.upper)
        base = rollout(base, u[None, 14:], DT)[1]
        e_max, a_max = max(e_max, cmd.position_error), max(a_max, cmd.orientation_error)
        for i in np.flatnonzero((q <= lo) | (q >= hi)):
            first.setdefault(ARM_JOINTS[i], t)
        if k % 100 == 0:
            samples.append({"t": round(t, 2), "position_error_m": round(cmd.position_error, 4),
                            "orientation_error_deg": round(math.degrees(cmd.orientation_error), 2),
                            "base_yaw_deg": round(math.degrees(base[2]), 2),
                            "at_limit": [ARM_JOINTS[i] for i in np.flatnonzero((q <= lo) | (q >= hi))]})
        beyond = cmd.position_error > limits_e or cmd.orientation_error > limits_a
        over = over + DT if beyond else 0.0
        if stopped is None and over >= tp["give_up_time"] - 1e-9:
            stopped = round(t, 2)
            if tp["give_up"]:
                break
    end = stopped if stopped is not None else person.duration + tail
    return LoopResult(stopped is None, stopped, math.degrees(person.turned(end)), e_max, math.degrees(a_max),
                      samples, first, c.solver.relaxations, 0 if layer is None else layer.counts["plans"])
