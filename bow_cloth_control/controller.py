"""One control tick from state to command, shared by the nodes, the tests and the benchmark (pure)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bow_cloth_control.kinematics import BowKinematics, HeadCamera, point_in_odom
from bow_cloth_control.task_controller import TaskCommand, TaskController, TaskGains
from bow_cloth_control.task_frame import TaskFrame
from bow_cloth_control.wholebody_qp import N_INEQUALITY, QpLimits, QpResult, QpSolver, QpWeights, Sight, build_qp


@dataclass(frozen=True)
class Tick:
    command: TaskCommand
    result: QpResult
    grippers: list


class WholeBodyController:
    """Task controller (eqs. 5-7) feeding the whole-body QP (eqs. 8-11)."""

    def __init__(self, kinematics: BowKinematics | None = None, gains: TaskGains = TaskGains(),
                 weights: QpWeights = QpWeights(), limits: QpLimits | None = None, q_nominal=None,
                 urdf_file: str | None = None):
        """``urdf_file``: the robot model (default the shipped URDF) of the kinematics, unless given, and the head
        camera."""
        self.kin = kinematics or BowKinematics(urdf_file)
        self.task = TaskController(gains)
        self.weights = weights
        self.limits = limits or QpLimits(self.kin.lower, self.kin.upper, self.kin.velocity)
        self.q_nominal = None if q_nominal is None else np.asarray(q_nominal, dtype=float)
        self.solver = QpSolver(0 if weights.gripper_orientation > 0 else 6, N_INEQUALITY)
        self.camera = HeadCamera(urdf_file)  # read from the URDF now: the first tick with hands must not wait for it

    def T_odom_torso(self, base) -> np.ndarray:
        return self.kin.T_odom_torso(base)

    def capture(self, q: np.ndarray, base) -> None:
        """Fix the grippers' orientation offsets (eq. 7) and the posture target to the current state."""
        (R_l, p_l, _), (R_r, p_r, _) = self.kin.grippers(q, base)
        self.task.capture(R_l, R_r, p_l, p_r)
        if self.q_nominal is None:
            self.q_nominal = np.array(q, dtype=float)

    def tick_task(self, q: np.ndarray, base, desired: TaskFrame, feed_forward: np.ndarray | None = None):
        """(grippers, eqs. 5-7's command); ``feed_forward`` (7,): the desired frame's velocity, or None."""
        grippers = self.kin.grippers(q, base)
        (R_l, p_l, _), (R_r, p_r, _) = grippers
        return grippers, self.task.command(R_l, p_l, R_r, p_r, desired, feed_forward)

    def sight(self, q: np.ndarray, base, hands, head_pan: float = 0.0) -> Sight | None:
        """The QP's input of the person's hands (2, 3) in odom, for its line-of-sight and person rows (None: no
        hands known)."""
        if hands is None:
            return None
        camera, J_camera = point_in_odom(self.camera.origin(head_pan), base)
        return Sight(camera, J_camera, np.asarray(hands, dtype=float), *self.kin.arm_skeletons_stacked(q, base),
                     np.asarray(base, dtype=float))

    def head_pan_towards(self, base, point: np.ndarray) -> float:
        """The head pan [rad] that turns the camera towards ``point`` (odom), within the URDF's limits less
        0.05 rad: the camera keeps the person in its field of view when the base lags in a turn."""
        x, y, theta = base
        c, s = math.cos(theta), math.sin(theta)
        d = np.asarray(point, dtype=float)[:2] - (x, y)
        local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]]) - self.camera.axis_origin[:2]
        lo, hi = self.camera.limits
        return float(np.clip(math.atan2(local[1], local[0]), lo + 0.05, hi - 0.05))

    def tick_qp(self, q: np.ndarray, base, grippers, command: TaskCommand, sight: Sight | None = None,
                base_plan: np.ndarray | None = None, plan_weight: float = 0.0) -> QpResult:
        """The QP of this tick; with ``base_plan`` (v, omega) the cost also holds plan_weight |u_B - base_plan|^2:
        the base follows the predictive layer's plan while the arms keep the grippers on their task."""
        problem = build_qp(grippers, q, self.q_nominal, self.T_odom_torso(base), command, self.limits, self.weights,
                           sight)
        if base_plan is not None and plan_weight > 0.0:
            problem.H[14:, 14:] += plan_weight * np.eye(2)
            problem.g[14:] -= plan_weight * np.asarray(base_plan, dtype=float)
        return self.solver.solve(problem)

    def tick(self, q: np.ndarray, base, desired: TaskFrame) -> Tick:
        grippers, command = self.tick_task(q, base, desired)
        return Tick(command, self.tick_qp(q, base, grippers, command), grippers)
