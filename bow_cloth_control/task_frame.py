"""The dual-hand task frame psi = (p, q, w) of eq. 1, one implementation for the person and the robot.

    y = p_rl / |p_rl|                     (from the right hand to the left, p_rl = p_left - p_right)
    x = (p_rl x z) / |p_rl x z|           (horizontal, pointing away from the holder: outwards)
    z' = x x y                            (= (p_rl x z) x p_rl normalised; up-ish)
    p = (p_left + p_right) / 2,  w = |p_left - p_right|

Quaternions are scalar-first (w, x, y, z), as in the paper and general-robotics-toolbox.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bow_cloth_control.quaternions import R2q, q2R

Z_UP = np.array([0.0, 0.0, 1.0])


class TaskFrameError(ValueError):
    """The hands do not define a frame (coincident, or one straight above the other)."""


@dataclass(frozen=True)
class TaskFrame:
    """psi_OX of eq. 1: position p (3,) [m], orientation quat_wxyz (4,), hand separation w [m]."""

    p: np.ndarray
    quat_wxyz: np.ndarray
    w: float

    @property
    def R(self) -> np.ndarray:
        """Rotation (3, 3): columns x (outwards), y (right to left hand), z."""
        return q2R(self.quat_wxyz)

    def hands(self) -> tuple[np.ndarray, np.ndarray]:
        """(p_left, p_right) (3,) each: p +- (w / 2) R y (the rigid translations of section III-A)."""
        y = self.R[:, 1]
        return self.p + 0.5 * self.w * y, self.p - 0.5 * self.w * y


def rotation_from_hands(p_left: np.ndarray, p_right: np.ndarray, min_horizontal: float = 1e-6) -> np.ndarray:
    """R_OX_t of eq. 1 (3, 3) from the two hand positions."""
    p_rl = np.asarray(p_left, dtype=float) - np.asarray(p_right, dtype=float)
    w = np.linalg.norm(p_rl)
    if not np.isfinite(w) or w < 1e-9:
        raise TaskFrameError(f"hands {p_left} and {p_right} coincide or are not finite")
    x = np.array([p_rl[1], -p_rl[0], 0.0])  # p_rl x z
    if np.linalg.norm(x) < min_horizontal * w:
        raise TaskFrameError("the line between the hands is vertical: eq. 1 has no outward axis")
    x /= np.linalg.norm(x)
    y = p_rl / w
    z = np.array([x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]])  # x cross y
    return np.column_stack([x, y, z])


def task_frame(p_left: np.ndarray, p_right: np.ndarray) -> TaskFrame:
    """psi of eq. 1 from the left and right hand (or gripper) positions (3,) [m]."""
    R = rotation_from_hands(p_left, p_right)
    p_left, p_right = np.asarray(p_left, dtype=float), np.asarray(p_right, dtype=float)
    return TaskFrame((p_left + p_right) / 2.0, R2q(R), float(np.linalg.norm(p_left - p_right)))
