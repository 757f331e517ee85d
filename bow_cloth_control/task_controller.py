"""The task controller of section III-A: eqs. 5, 6 and 7 (pure).

From the measured gripper poses and the desired robot task frame psi_R^d = (p^d, q^d, w^d):

- eq. 5: [omega; v; w_dot]^d = -K_t [e_q0 e_qv; p - p^d; w - w^d], with e_q = q (x) conj(q^d)
  (the rotation from the desired to the current frame, in odom);
- eq. 6: the grippers' linear velocities v_Rl^d, v_Rr^d from that task velocity;
- eq. 7: the grippers' angular velocities that keep q_ORl = q_ORt (x) q_RtRl (and right), with the
  offsets q_RtRl, q_RtRr captured at start-up: omega_Rl^d = -K_E e_ql0 e_qlv, e_ql = q_ORl (x)
  conj(q_RtRl) (x) conj(q^d).

Quaternions are scalar-first (w, x, y, z), as in general-robotics-toolbox (the tests check ours against it).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bow_cloth_control.quaternions import R2q, quat_conj, quat_error_term, quat_multiply
from bow_cloth_control.task_frame import TaskFrame, task_frame


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class TaskGains:
    """K_t = diag(orientation (3), position (3), width (1)) [1/s]; K_E (6) for eq. 7 [1/s]."""

    orientation: float = 1.0
    position: float = 1.0
    width: float = 1.0
    keep_orientation: float = 2.0

    def __post_init__(self):
        if min(self.orientation, self.position, self.width, self.keep_orientation) <= 0:
            raise ValueError(f"gains must be positive: {self}")


@dataclass(frozen=True)
class TaskCommand:
    """What the whole-body QP is asked for, in odom: linear (v_T^d: left (3), right (3)) [m/s] and angular
    (omega_E^d: left (3), right (3)) [rad/s] gripper velocities, plus the errors that produced them."""

    v_left: np.ndarray
    v_right: np.ndarray
    omega_left: np.ndarray
    omega_right: np.ndarray
    task_velocity: np.ndarray  # (7,) [omega; v; w_dot] of eq. 5
    position_error: float  # [m]
    orientation_error: float  # [rad]
    width_error: float  # [m]


def task_velocity(current: TaskFrame, desired: TaskFrame, gains: TaskGains) -> np.ndarray:
    """Eq. 5: (7,) [omega (3), v (3), w_dot]."""
    e = quat_multiply(current.quat_wxyz, quat_conj(desired.quat_wxyz))
    return -np.concatenate([gains.orientation * quat_error_term(e), gains.position * (current.p - desired.p),
                            [gains.width * (current.w - desired.w)]])


def gripper_velocities(frame: TaskFrame, psi_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 6: (v_Rl^d, v_Rr^d) (3,) each from the task velocity (7,)."""
    y = frame.R[:, 1]
    omega, v, w_dot = psi_dot[:3], psi_dot[3:6], psi_dot[6]
    half = 0.5 * frame.w * skew(y)
    return -half @ omega + v + 0.5 * y * w_dot, half @ omega + v - 0.5 * y * w_dot


class TaskController:
    """Eqs. 5-7 with the orientation offsets of the grippers captured by :meth:`capture`."""

    def __init__(self, gains: TaskGains = TaskGains()):
        self.gains = gains
        self.q_t_left = None  # q_RtRl
        self.q_t_right = None

    @property
    def ready(self) -> bool:
        return self.q_t_left is not None

    def capture(self, R_left: np.ndarray, R_right: np.ndarray, p_left: np.ndarray, p_right: np.ndarray) -> None:
        """Record q_RtRl = conj(q_ORt) (x) q_ORl (and right) from the current gripper poses."""
        frame = task_frame(p_left, p_right)
        q_inv = quat_conj(frame.quat_wxyz)
        self.q_t_left = quat_multiply(q_inv, R2q(R_left))
        self.q_t_right = quat_multiply(q_inv, R2q(R_right))

    def command(self, R_left, p_left, R_right, p_right, desired: TaskFrame) -> TaskCommand:
        if not self.ready:
            raise RuntimeError("capture() the gripper orientation offsets first")
        current = task_frame(p_left, p_right)
        psi_dot = task_velocity(current, desired, self.gains)
        v_left, v_right = gripper_velocities(current, psi_dot)
        q_d_inv = quat_conj(desired.quat_wxyz)
        omegas = []
        for R, q_off in ((R_left, self.q_t_left), (R_right, self.q_t_right)):
            e = quat_multiply(quat_multiply(R2q(R), quat_conj(q_off)), q_d_inv)
            omegas.append(-self.gains.keep_orientation * quat_error_term(e))
        e_frame = quat_multiply(current.quat_wxyz, q_d_inv)
        angle = 2.0 * float(np.arctan2(np.linalg.norm(e_frame[1:]), abs(e_frame[0])))
        return TaskCommand(v_left, v_right, omegas[0], omegas[1], psi_dot,
                           float(np.linalg.norm(current.p - desired.p)), angle, float(current.w - desired.w))
