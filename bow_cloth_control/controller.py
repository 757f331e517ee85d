"""One control tick from state to command, shared by the nodes, the tests and the benchmark (pure)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bow_cloth_control.kinematics import BowKinematics, planar_transform
from bow_cloth_control.task_controller import TaskCommand, TaskController, TaskGains
from bow_cloth_control.task_frame import TaskFrame
from bow_cloth_control.wholebody_qp import QpLimits, QpResult, QpSolver, QpWeights, build_qp


@dataclass(frozen=True)
class Tick:
    command: TaskCommand
    result: QpResult
    grippers: list


class WholeBodyController:
    """Task controller (eqs. 5-7) feeding the whole-body QP (eqs. 8-11)."""

    def __init__(self, kinematics: BowKinematics | None = None, gains: TaskGains = TaskGains(),
                 weights: QpWeights = QpWeights(), limits: QpLimits | None = None, q_nominal=None):
        self.kin = kinematics or BowKinematics()
        self.task = TaskController(gains)
        self.weights = weights
        self.limits = limits or QpLimits(self.kin.lower, self.kin.upper, self.kin.velocity)
        self.q_nominal = None if q_nominal is None else np.asarray(q_nominal, dtype=float)
        self.solver = QpSolver(6, 16 + 5)

    def T_odom_torso(self, base) -> np.ndarray:
        return planar_transform(*base) @ self.kin.T_base_torso

    def capture(self, q: np.ndarray, base) -> None:
        """Fix the grippers' orientation offsets (eq. 7) and the posture target to the current state."""
        (R_l, p_l, _), (R_r, p_r, _) = self.kin.grippers(q, base)
        self.task.capture(R_l, R_r, p_l, p_r)
        if self.q_nominal is None:
            self.q_nominal = np.array(q, dtype=float)

    def tick_task(self, q: np.ndarray, base, desired: TaskFrame):
        grippers = self.kin.grippers(q, base)
        (R_l, p_l, _), (R_r, p_r, _) = grippers
        return grippers, self.task.command(R_l, p_l, R_r, p_r, desired)

    def tick_qp(self, q: np.ndarray, base, grippers, command: TaskCommand) -> QpResult:
        problem = build_qp(grippers, q, self.q_nominal, self.T_odom_torso(base), command, self.limits, self.weights)
        return self.solver.solve(problem)

    def tick(self, q: np.ndarray, base, desired: TaskFrame) -> Tick:
        grippers, command = self.tick_task(q, base, desired)
        return Tick(command, self.tick_qp(q, base, grippers, command), grippers)
